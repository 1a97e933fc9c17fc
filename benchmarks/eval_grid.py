"""Wall time of ``lyajax eval``'s compiled grid: impulse forces and a 64-value parameter sweep.

Trains a short LAC run on ``cartpole-cost`` (the thesis's 256-256 networks; only its
shapes matter here, ``--train-steps`` env steps per seed), then times two evaluation
programs over conditions x seeds x episodes, compile separately from the run:

- ``impulse``: ``--forces`` single impulses at step 100 (thesis Table 5-4 protocol);
- ``sweep``: the pole half-length at ``--sweep-values`` values from 0.1 to 2.0 m (the LAC
  paper's parametric-variation protocol).

Writes ``--out`` (default ``benchmarks/results/eval_grid_<device>.json``) with the device,
versions, the configuration and both rows.

Usage::

    python -m benchmarks.eval_grid [--seeds 10] [--episodes 50] [--sweep-values 64]
    python -m benchmarks.eval_grid --tiny     # CPU smoke run
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks import common
from lyajax import cli
from lyajax.evaluation import command, protocols
from lyajax.evaluation.loading import load_run

TINY_SETS = (
    "actor_hidden=16,16",
    "lyapunov_hidden=16,16",
    "warmup_steps=200",
    "eval_every=500",
    "grad_steps_per_iter=2",
    "batch_size=32",
)


def train_short(out: Path, seeds: int, steps: int, tiny: bool) -> None:
    """A short LAC run whose final parameters the grids evaluate."""
    argv = [
        "train",
        "--algo",
        "lac",
        "--env",
        "cartpole-cost",
        "--seeds",
        f"0-{seeds - 1}",
        "--steps",
        str(steps),
        "--out",
        str(out),
        "--no-progress",
    ]
    for s in TINY_SETS if tiny else ("warmup_steps=500", "eval_every=1000"):
        argv += ["--set", s]
    if cli.main(argv) != 0:
        raise RuntimeError("training the evaluated run failed")


def rows(run_dir: Path, args: argparse.Namespace) -> list[dict]:
    """Time both grids; one row each."""
    loaded = load_run(run_dir)
    forces = [float(f) for f in args.forces.split(",")]
    dists = [
        (f"F={f:g}", {"impulse": f}, protocols.make_disturbance(impulse=f, impulse_at=100))
        for f in forces
    ]
    values = [float(v) for v in np.linspace(0.1, 2.0, args.sweep_values)]
    grids = {
        "impulse": protocols.grid(dists, []),
        "sweep": protocols.grid([("none", {}, protocols.make_disturbance())], [("length", values)]),
    }
    out = []
    for name, conds in grids.items():
        _, timing = command.run_grid(loaded, conds, args.episodes)
        out.append(
            {
                "grid": name,
                "conditions": len(conds),
                "seeds": len(loaded.seeds),
                "episodes_per_seed": args.episodes,
                **timing,
                "env_steps_per_s": timing["episodes"] * timing["horizon"] / timing["run_s"],
            }
        )
        common.write_json(args.out, {**record_head(args), "rows": out})
        print(
            f"{name}: {timing['episodes']} episodes, compile {timing['compile_s']:.1f} s, "
            f"run {timing['run_s']:.3f} s",
            file=sys.stderr,
        )
    return out


def record_head(args: argparse.Namespace) -> dict:
    return {
        "benchmark": "eval_grid",
        "environment": common.environment_record(),
        "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--episodes", type=int, default=50, help="episodes per seed and condition")
    p.add_argument("--forces", default="80,85,90,95,100,110,120,150")
    p.add_argument("--sweep-values", type=int, default=64)
    p.add_argument("--train-steps", type=int, default=2000)
    p.add_argument("--tiny", action="store_true", help="CPU smoke run (2 seeds, small nets)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    if args.tiny:
        args.seeds, args.episodes, args.sweep_values, args.train_steps = 2, 4, 4, 1000
    if args.out is None:
        args.out = Path("benchmarks/results") / f"eval_grid_{common.device_tag()}.json"
    with tempfile.TemporaryDirectory() as tmp:
        train_short(Path(tmp) / "lac", args.seeds, args.train_steps, args.tiny)
        rows(Path(tmp) / "lac", args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
