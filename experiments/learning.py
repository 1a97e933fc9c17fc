"""Learning-curve experiments: several algorithms (or settings) on one task, over seeds.

An :class:`Experiment` names its runs (``label -> (algo, env, --set items, steps)``) and
the metrics of its figure; :func:`main` trains every run (resumable, through
``lyajax train``), then writes ``experiments/results/<name>.json`` (per run: the config,
every seed's final value and the per-evaluation mean and sd of each metric, the largest
seed-mean safety cost over the last fifth of training, the diverged physics steps on MJX
tasks, wall time, device and versions)
and ``<name>.png`` (mean ± 1 sd over seeds against env steps, one panel per metric, as
the thesis's figures). ``steps=None`` means the run's thesis budget (the agent module's
default loop config).

The report also writes ``<name>.md``, a ready-to-read table (:mod:`experiments.tables`).
Budgets are the thesis ones unless ``--steps N --budget-reason TEXT`` overrides every
selected run's, and ``--fast-solver`` trains the MJX runs on their ``-fast`` solver (results
``<name>_fast.*``); each run's entry has a ``budget`` object (``steps``, ``thesis_steps``,
``reason``; :mod:`experiments.budgets`), the reason kept next to the run for later reports.

``--quick`` shrinks every run to a few thousand env steps with small networks (a CPU
smoke run for the tests); its results go to ``<name>_quick.*``. A run off the module's
default seeds (:attr:`Experiment.seeds`, 0-9) or the thesis budgets gets its own run
folders and results name (``<name>_fast_4x100000.*``, ``<name>_4seeds.*``;
:func:`size_name`), so it never overwrites the default-size result. A report keeps the
rows of the earlier one at the same name whose runs it does not find (``"kept": true``),
and refuses to write anything when it finds no run at all.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from experiments import budgets, harness, learning_args, tables
from experiments.experiment import Experiment
from experiments.result_names import size_suffix
from lyajax import runs

OFF_QUICK = (
    "eval_every=1000",
    "eval_episodes=2",
    "warmup_steps=500",
    "grad_steps_per_iter=5",
    "batch_size=32",
)
ON_QUICK = (
    "num_envs=1",
    "unroll_length=256",
    "eval_every=512",
    "eval_episodes=2",
    "num_minibatches=4",
)
ON_POLICY = ("ppo", "lppo", "sppo", "cpo", "lcpo")


def cmdp_runs(env: str) -> dict:
    """The six CMDP algorithms of the thesis's safe-RL figures at their default settings."""
    return {a: (a, env, (), None) for a in ("lsac", "ssac", "sac", "lppo", "sppo", "ppo")}


def mdp_runs(env: str, alpha3_cost: float, steps: int | None = None) -> dict:
    """LAC with the value and the cost Lyapunov function (Table 5-3's alpha3), and SAC."""
    return {
        "lac-value": ("lac", env, (), steps),
        "lac-cost": ("lac", env, ("lyapunov=cost", f"alpha3={alpha3_cost}"), steps),
        "sac": ("sac", env, (), steps),
    }


def quick_sets(algo: str, env: str = "") -> tuple:
    """The --quick loop settings of an algorithm's family (on MJX tasks, 2 envs per seed
    instead of the costly-env default so that one update fits the quick budget)."""
    if algo not in ON_POLICY:
        return OFF_QUICK
    from envs_jax.mjx import NAMES

    sets = ON_QUICK if algo not in ("cpo", "lcpo") else ON_QUICK[:-1]  # no minibatches
    return (*sets, "num_envs=2") if env in NAMES else sets


def with_quick(algo: str, env: str, sets: tuple) -> tuple:
    """A run's ``--set`` items followed by the quick ones, which override them, except that
    a single-env run (``num_envs=1``) stays single-env."""
    single = "num_envs=1" in sets
    quick = quick_sets(algo, env)
    return (*sets, *(q for q in quick if not (single and q.startswith("num_envs="))))


def unpack(run: tuple) -> tuple:
    """``(algo, env, sets, steps, sweep items)`` of a run declaration (sweep: ``()``)."""
    algo, env, sets, steps, *rest = run
    return algo, env, sets, steps, tuple(rest[0]) if rest else ()


def metrics_table(run_dir: Path, sweep: int | None = None) -> dict:
    """The columns of a run's ``metrics.csv`` (the rows of grid point ``sweep`` only)."""
    table = runs.read_metrics(run_dir / runs.METRICS)
    if sweep is None:
        return table
    return {k: v[table["sweep"] == sweep] for k, v in table.items()}


def curves(run_dir: Path, metrics: tuple, sweep: int | None = None) -> dict:
    """Per metric: env steps, per-eval mean and sd over seeds, each seed's final value
    (of grid point ``sweep`` of a swept run)."""
    table = metrics_table(run_dir, sweep)
    steps = np.unique(table["env_steps"])
    out = {"env_steps": [int(s) for s in steps]}
    for m in metrics:
        if m not in table:
            continue
        per = np.stack([table[m][table["env_steps"] == s] for s in steps])  # [evals, seeds]
        mean = per.mean(axis=1)
        tail = mean[-max(1, len(mean) // 5) :]
        out[m] = {
            "mean": mean.tolist(),
            "sd": per.std(axis=1).tolist(),
            "final_per_seed": per[-1].tolist(),
            "final_mean": float(per[-1].mean()),
            "final_sd": float(per[-1].std()),
            "max_last_fifth": float(tail.max()),
        }
    return out


def diverged_steps(run_dir: Path, sweep: int | None = None) -> dict | None:
    """Diverged physics steps summed over every chunk and seed (of grid point ``sweep``):
    ``{"train": ..., "eval": ...}`` from ``train/diverged`` and ``eval/diverged``;
    ``None`` for envs that do not report divergence (the classic ones)."""
    table = metrics_table(run_dir, sweep)
    cols = {part: f"{part}/diverged" for part in ("train", "eval")}
    if not any(c in table for c in cols.values()):
        return None
    return {p: float(np.nansum(table[c])) if c in table else None for p, c in cols.items()}


def with_budget(entry: dict, run_dir: Path, config: dict, declared: int | None) -> dict:
    """``entry`` (with its ``curves``) plus its ``budget`` object."""
    reached = (entry["curves"]["env_steps"] or [None])[-1]
    budget = budgets.record(run_dir, config, declared, entry["finished"], reached)
    return entry | {"budget": budget}


def training_seconds(run_dir: Path) -> dict | None:
    """Compile and run seconds summed over every training invocation of a run (and its
    sweep groups), from ``timing.json``; ``None`` for runs trained before it existed."""
    entries = [e for d in (run_dir, *sorted(run_dir.glob("group-*"))) for e in runs.read_timing(d)]
    if not entries:
        return None
    total = {k: sum(float(e.get(k) or 0.0) for e in entries) for k in ("compile_s", "run_s")}
    devices = sorted({str(e.get("device")) for e in entries})
    return total | {"invocations": len(entries), "devices": devices}


def run_dir_of(exp: Experiment, root: Path, label: str) -> Path:
    """Where run ``label`` lives: ``root / label``, or for a run of ``exp.shared`` the other
    module's folder of the same size (``runs/ablation_lyapunov_4x100000`` ->
    ``runs/mdp_cartpole_4x100000/lac-value``); a ``--root`` not named after the experiment
    keeps every run under it."""
    if label not in exp.shared or not root.name.startswith(exp.name):
        return root / label
    module, other = exp.shared[label].split("/")
    return root.parent / (module + root.name[len(exp.name) :]) / other


def summarise(exp: Experiment, root: Path, walls: dict) -> dict:
    """Everything the experiment has produced so far under ``root`` (and in the folders of
    its shared runs)."""
    data = {}
    for label in exp.runs:
        run_dir = run_dir_of(exp, root, label)
        if not (run_dir / runs.METRICS).is_file():
            continue
        config = runs.read_config(run_dir)
        declared = unpack(exp.runs[label])[3]
        entry = {
            "algo": config["algo"],
            "env": config["env"],
            "sets": config["sets"],
            "steps": config["steps"],
            "seeds": config["seeds"],
            "num_envs": config.get("config", {}).get("train", {}).get("num_envs"),
            "finished": runs.finished(run_dir),
            "versions": config.get("versions", {}),
            "wall_s": walls.get(label),
            "training_s": training_seconds(run_dir),
        }
        if "sweep" not in config:
            entry |= {"curves": curves(run_dir, exp.metrics), "diverged": diverged_steps(run_dir)}
            data[label] = with_budget(entry, run_dir, config, declared)
            continue
        for p, point in enumerate(config["sweep"]["labels"]):
            point_entry = entry | {
                "sweep_point": point,
                "program_wall_s": walls.get(label),
                "curves": curves(run_dir, exp.metrics, sweep=p),
                "diverged": diverged_steps(run_dir, sweep=p),
            }
            data[f"{label} {point}"] = with_budget(point_entry, run_dir, config, declared)
    return {"experiment": exp.name, "claim": exp.claim, "runs": data}


def plot(exp: Experiment, data: dict, path: Path) -> dict:
    """Mean ± 1 sd over seeds per run, one panel per metric; the labels of the lines drawn
    in each panel (a run without the metric has none there)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(exp.metrics), figsize=(5.5 * len(exp.metrics), 4))
    for ax, m in zip(np.atleast_1d(axes), exp.metrics):
        for label, run in data["runs"].items():
            c = run["curves"].get(m)
            if c is None:
                continue
            x = np.asarray(run["curves"]["env_steps"]) / 1e3
            mean, sd = np.asarray(c["mean"]), np.asarray(c["sd"])
            (line,) = ax.plot(x, mean, label=label)
            ax.fill_between(x, mean - sd, mean + sd, alpha=0.2, color=line.get_color())
        ax.set_xlabel("env steps (thousands)")
        ax.set_ylabel(m)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    envs = sorted({run["env"] for run in data["runs"].values()})
    fig.suptitle(f"{exp.name} ({', '.join(envs)})" if envs else exp.name)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    drawn = {
        m: [ln.get_label() for ln in ax.get_lines()]
        for ax, m in zip(np.atleast_1d(axes), exp.metrics)
    }
    plt.close(fig)
    return drawn


def train_all(exp: Experiment, args: argparse.Namespace, root: Path) -> dict:
    """Train (or resume, or keep) every selected run; wall seconds of each label trained
    by this call (a finished run kept as it is has none)."""
    walls = {}
    start = time.monotonic()
    for label in args.labels:
        algo, env, sets, steps, sweep = unpack(exp.runs[label])
        env = learning_args.fast_variant(env) if args.fast_solver else env
        reason = None
        if args.quick:
            sets, steps = with_quick(algo, env, sets), 3000 if algo not in ON_POLICY else 1024
            reason = budgets.QUICK_REASON
        if args.steps is not None:
            steps, reason = args.steps, args.budget_reason
        extra = []
        if args.time_limit is not None:
            left = args.time_limit - (time.monotonic() - start)
            if left < 30:
                harness.log(f"{exp.name}/{label}: not started (time limit)")
                continue
            extra += ["--time-limit", f"{left:.0f}"]
        t0 = time.perf_counter()
        seeds = "0-1" if args.quick else args.seeds
        run_dir = run_dir_of(exp, root, label)
        if harness.train(run_dir, algo, env, sets, steps, seeds, extra, sweep) == 0:
            continue  # finished before (or training stopped by a signal): nothing new
        limited = args.time_limit is not None
        budgets.note_training(run_dir, steps if reason else None, reason, limited)
        walls[label] = time.perf_counter() - t0
        harness.log(f"{exp.name}/{label}: {walls[label]:.0f} s")
    return walls


def no_runs_message(exp: Experiment, root: Path) -> str:
    """Why a report found nothing to report, with the run folders of the experiment that
    do exist beside ``root`` (a run off the default size lives in its own)."""
    near = sorted(p.name for p in root.parent.glob(f"{exp.name}*") if p.is_dir())
    hint = f"; beside it: {', '.join(near)}" if near else ""
    return (
        f"{exp.name}: no trained run under {root} (none of {', '.join(exp.runs)} has a "
        f"{runs.METRICS}){hint}. A run trained with --steps, --seeds, --quick or --fast-solver "
        "is reported by the same options (or --root); nothing was written."
    )


def earlier_runs(path: Path, fresh: dict) -> dict:
    """The entries of the earlier report at ``path`` whose labels ``fresh`` lacks, marked
    ``"kept": True``: a report of some runs never drops the others' finished results."""
    if not path.is_file():
        return {}
    try:
        earlier = json.loads(path.read_text())["runs"]
        if not isinstance(earlier, dict):
            raise TypeError(f"'runs' is a {type(earlier).__name__}, not an object")
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise SystemExit(
            f"{path}: the earlier report is unreadable ({err}); it may hold finished "
            "results, so it is not overwritten: move it away or repair it"
        ) from None
    return {k: v | {"kept": True} for k, v in earlier.items() if k not in fresh}


def shared_runs(exp: Experiment, results: Path, stem: str, fresh: dict) -> dict:
    """The rows of ``exp.shared`` runs that ``fresh`` lacks, taken from the other module's
    report of the same size (``ablation_lyapunov_4x100000`` reads ``value`` from
    ``mdp_cartpole_4x100000.json``'s ``lac-value``), marked ``"kept"`` and ``"from"``: a
    shared run trained on another machine is reported once its module's report is here."""
    if not stem.startswith(exp.name):  # a results name of the user's: no size to match
        return {}
    found = {}
    for label, target in exp.shared.items():
        module, other = target.split("/")
        path = results / f"{module}{stem[len(exp.name) :]}.json"
        if label in fresh or not path.is_file():
            continue
        row = earlier_runs(path, {}).get(other)
        if row is not None:
            found[label] = row | {"from": f"{path.name} ({other})"}
    return found


def report(exp: Experiment, root: Path, results: Path, stem: str, walls: dict) -> None:
    """``<results>/<stem>.json``, ``.png`` and ``.md`` of what exists under ``root``, with
    the rows of shared runs from their module's report and of an earlier report there
    whose runs are not under ``root`` kept."""
    data = summarise(exp, root, walls)
    data["runs"] |= shared_runs(exp, results, stem, data["runs"])
    if not data["runs"]:
        raise SystemExit(no_runs_message(exp, root))
    kept = earlier_runs(results / f"{stem}.json", data["runs"])
    if kept:
        harness.log(f"{exp.name}: kept from the earlier report: {', '.join(kept)}")
    data["runs"] |= kept
    results.mkdir(parents=True, exist_ok=True)
    runs.write_json(results / f"{stem}.json", data)
    plot(exp, data, results / f"{stem}.png")
    tables.write(results / f"{stem}.md", data, exp.metrics)
    harness.log(f"wrote {results / stem}.json, .png and .md")


def size_name(exp: Experiment, args: argparse.Namespace) -> str:
    """The results-name suffix of a run off the experiment's default seeds or the thesis
    budgets (``_4x100000``, ``_4seeds``, ``_seeds4-7``;
    :func:`experiments.result_names.size_suffix`), so that it never overwrites a
    default-size result."""
    seeds, default = runs.parse_seeds(args.seeds), runs.parse_seeds(exp.seeds)
    return size_suffix(seeds, args.steps, default, None)


def main(exp: Experiment, argv=None) -> int:
    """Command line of an experiment module (see the module docstring)."""
    args = learning_args.parse(exp, argv)
    stem = f"{exp.name}_quick" if args.quick else exp.name
    stem += "_fast" if args.fast_solver else ""
    stem += "" if args.quick else size_name(exp, args)
    root = args.root or Path("runs") / stem
    walls = train_all(exp, args, root) if "train" in args.stage else {}
    if "report" in args.stage:
        report(exp, root, args.results, stem, walls)
    return 0
