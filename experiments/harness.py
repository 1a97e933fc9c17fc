"""Shared steps of the experiment scripts: train (or resume, or keep) a run, evaluate it.

Every experiment keeps its run directories under one root (``runs/<experiment>/`` by
default, outside git) and writes its summary to ``experiments/results/``. Each step is
idempotent, so an experiment longer than one GPU call is simply started again: finished
runs are kept, an interrupted run resumes from its checkpoint, an evaluation that exists
is read back instead of recomputed.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lyajax import cli, runs
from lyajax.evaluation import command as eval_command
from lyajax.evaluation import protocols as P
from lyajax.evaluation import summary
from lyajax.evaluation.loading import load_run

RESULTS = Path(__file__).resolve().parent / "results"
_STOPPED = False  # a training of this process was stopped (SIGTERM): train no more


def log(msg: str) -> None:
    """Progress line on stderr with a wall-clock stamp."""
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def train(
    out: Path,
    algo: str,
    env: str,
    sets: Sequence[str],
    steps: int | None,
    seeds: str,
    extra: Sequence[str] = (),
    sweep: Sequence[str] = (),
) -> float:
    """Train ``out`` unless finished; resume it if a checkpoint exists. Returns wall seconds.

    ``steps=None``: the run's default budget (the agent module's loop config). ``sweep``:
    ``--sweep`` items (one swept program, :mod:`lyajax.sweep`); ``extra``: more options.

    Raises:
        RuntimeError: the training command failed (its exit status in the message).
    """
    global _STOPPED
    if (out / runs.PARAMS).is_file() or _STOPPED:
        return 0.0
    t0 = time.perf_counter()
    if (out / runs.CHECKPOINT).is_file() or (out / "group-0" / runs.CHECKPOINT).is_file():
        argv = ["train", "--resume", str(out)]
    else:
        argv = ["train", "--algo", algo, "--env", env, "--seeds", seeds, "--out", str(out)]
        argv += ["--force"] + (["--steps", str(steps)] if steps is not None else [])
        for s in sets:
            argv += ["--set", s]
        for s in sweep:  # a resumed sweep takes its grid from config.json
            argv += ["--sweep", s]
    rc = cli.main([*argv, "--no-progress", *extra])
    if rc != 0 and not (out / runs.CHECKPOINT).is_file():
        raise RuntimeError(f"lyajax {' '.join(argv)} exited with {rc}")
    if rc != 0:  # stopped by a signal: evaluate what exists, start no further training
        _STOPPED = True
        log(f"{out.name}: training stopped (exit {rc}); its checkpoint is kept")
    return time.perf_counter() - t0


def has_run(out: Path) -> bool:
    """Whether ``out`` is a run directory (a training started there; maybe not finished)."""
    return (out / runs.CONFIG).is_file()


def impulse_conditions(forces: Sequence[float], at: int) -> list:
    """One condition per force of a single impulse at step ``at``."""
    dists = [
        (f"impulse F={f:g}", {"impulse": f}, P.make_disturbance(impulse=f, impulse_at=at))
        for f in forces
    ]
    return P.grid(dists, [])


def evaluate(
    run_dir: Path, name: str, conditions: list, episodes: int, seeds: Sequence[int] | None = None
) -> dict:
    """``run_dir/eval/<name>.json`` (computed once; read back when it exists).

    A run without ``params.npz`` (stopped early) is evaluated at its checkpoint, and its
    evaluation is recomputed on the next call so that it follows the training.
    """
    path = run_dir / "eval" / f"{name}.json"
    if path.is_file() and (run_dir / runs.PARAMS).is_file():
        cached = json.loads(path.read_text())
        if cached.get("policy") == runs.PARAMS:
            return cached
    # a run stopped before the end (e.g. a GPU call's time limit) is evaluated at its
    # latest checkpoint; the record's "policy" names the env step
    loaded = load_run(run_dir, seeds=seeds, checkpoint=not (run_dir / runs.PARAMS).is_file())
    rec, timing = eval_command.run_grid(loaded, conditions, episodes)
    rows = summary.summarise(rec, conditions, loaded.seeds)
    record = {
        "run_dir": str(run_dir),
        "algo": loaded.record["algo"],
        "env": loaded.env_name,
        "policy": loaded.source,
        "deterministic": True,
        "episodes_per_seed": episodes,
        "timing": timing,
        "versions": runs.versions(),
        "conditions": rows,
    }
    eval_command.write_results(run_dir / "eval", name, record, rec, rows)
    log(
        f"{run_dir.name}/{name}: {timing['episodes']} episodes, compile "
        f"{timing['compile_s']:.1f} s, run {timing['run_s']:.2f} s"
    )
    return record


def metric_summary(run_dir: Path, names: Sequence[str]) -> dict[str, Any]:
    """Mean over seeds of ``names`` at the last evaluation, and over the whole run."""
    table = runs.read_metrics(run_dir / runs.METRICS)
    last = table["env_steps"] == table["env_steps"].max()
    out = {}
    for n in names:
        if n in table:
            out[n] = {"final": float(table[n][last].mean()), "run_mean": float(table[n].mean())}
    return out
