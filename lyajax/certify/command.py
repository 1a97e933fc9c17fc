"""``lyajax certify RUN_DIR``: the sampled Lyapunov certificate of a trained run.

Writes ``RUN_DIR/certify/<name>.json`` (per seed: violation rate and distribution of the
decrease-condition residual, alpha3 margins, alpha1/alpha2, the bound A-7 for MSS, the
adversarial search; timings, versions), ``<name>.csv`` (one row per seed) and
``<name>.png`` (L along trajectories and the residual map on a 2-D slice). Training files
are never written. What this does and does not guarantee: docs/certificates.md.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path
from typing import Any

from lyajax import cli_options, runs

CSV_COLUMNS = (
    "seed",
    "transitions",
    "checked",
    "violation_rate",
    "mean_residual",
    "alpha3",
    "alpha3_margin_expectation",
    "alpha3_margin_pointwise",
    "alpha1",
    "alpha2",
    "bound_a7",
    "discounted_cost",
    "adversarial_max_residual",
    "adversarial_violations",
)


def csv_rows(record: dict) -> list[dict]:
    """One row per seed with :data:`CSV_COLUMNS` (empty where not applicable)."""
    rows = []
    for s in record["seeds"]:
        adv = s.get("adversarial", {})
        row = {k: s.get(k) for k in CSV_COLUMNS}
        row["adversarial_max_residual"] = adv.get("max_residual_fresh_keys")
        row["adversarial_violations"] = adv.get("violations_found")
        rows.append({k: "" if v is None else v for k, v in row.items()})
    return rows


def write_csv(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(CSV_COLUMNS), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    runs.atomic_write(path, lambda f: f.write(buf.getvalue().encode()))


def _margin(m) -> str:
    return "none" if m is None else m if isinstance(m, str) else f"{m:.4g}"


def summary_lines(record: dict) -> list[str]:
    """The printed table: one line per seed."""
    lines = [
        f"{record['algo']} {record['env']}: {record['mode'].upper()} condition on "
        f"{record['signal']}, {record['episodes']} episodes per seed"
    ]
    for s in record["seeds"]:
        if "violation_rate" not in s:
            lines.append(f"  seed {s['seed']}: {s.get('note', 'no samples')}")
            continue
        adv = s.get("adversarial")
        found = f", search: {adv['violations_found']}/{adv['starts']} violating" if adv else ""
        pointwise = _margin(s["alpha3_margin_pointwise"])
        lines.append(
            f"  seed {s['seed']}: violation rate {s['violation_rate']:.4f} of {s['checked']}, "
            f"alpha3 {s['alpha3']:g}, margin per state {pointwise}, in expectation "
            f"{_margin(s['alpha3_margin_expectation'])}{found}"
        )
        h = s.get("horizon_sum")
        if h:
            lines.append(
                f"    {h['horizon']}-step sum: fit corr {_margin(h['fit_corr'])}, the exact sum's "
                f"margin in expectation {_margin(h['exact_sum_margin_expectation'])}"
            )
    return lines


def cmd_certify(args: argparse.Namespace) -> int:
    """Load, certify, write the three files, print the table."""
    from lyajax.certify.certificate import certify_run
    from lyajax.certify.plot import plot_certificate

    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise ValueError(f"{run_dir}: no such run directory")
    name = args.name
    out_dir = cli_options.output_dir(args, "certify", name)
    dims = None
    if args.slice:
        try:
            dims = tuple(int(d) for d in args.slice.split(","))
        except ValueError:
            dims = ()
        if len(dims) != 2:
            raise ValueError(f"--slice {args.slice!r}: expected two dims, e.g. 2,3")
    seeds = runs.parse_seeds(args.seeds) if args.seeds else None
    record, arrays = certify_run(
        run_dir,
        checkpoint=args.checkpoint,
        seeds=seeds,
        episodes=args.episodes,
        eval_seed=args.eval_seed,
        deterministic=not args.stochastic,
        eta=args.eta,
        adversarial=not args.no_search,
        starts=args.starts,
        search_steps=args.search_steps,
        slice_dims=dims,
    )
    record["versions"] = runs.versions()
    out_dir.mkdir(exist_ok=True)
    runs.write_json(out_dir / f"{name}.json", record)
    write_csv(out_dir / f"{name}.csv", csv_rows(record))
    png = plot_certificate(out_dir / f"{name}.png", record, arrays)
    print("\n".join(summary_lines(record)))
    print(f"rollouts {record['timing']['rollout_s']:.1f} s -> {out_dir / name}.json, {png}")
    return 0


def register(sub: Any) -> None:
    """Add ``lyajax certify`` to the sub-command parsers of ``lyajax``."""
    c = cli_options.run_reader(
        sub,
        "certify",
        "check the Lyapunov decrease condition of a trained run (sampled certificate)",
        __doc__,
        verb="certify",
        episodes=1000,
    )
    c.add_argument(
        "--eta",
        type=float,
        default=0.0,
        help="UUB: edge set = safety cost > ETA (default 0, as the edge buffer)",
    )
    c.add_argument("--no-search", action="store_true", help="skip the adversarial search")
    c.add_argument("--starts", type=int, default=64, help="search start points per seed")
    c.add_argument("--search-steps", type=int, default=100, help="gradient steps per start")
    c.add_argument(
        "--slice",
        help="two obs dims of the residual map (default: the env's map_dims, CartPole "
        "theta,theta_dot = 2,3 and CartPole-Safe x,x_dot = 0,1; else 0,1)",
    )
    cli_options.add_output(c, "certify", "certificate", "default certificate")
    c.set_defaults(fn=cmd_certify)
