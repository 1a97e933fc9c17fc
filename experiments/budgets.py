"""Env-step budgets of the learning-curve runs: the thesis default, an override, its reason.

The thesis budgets are the default. A smaller one (``--steps N --budget-reason TEXT``, or
``--quick``) is written at train time to ``<run dir>/budget.json`` (``steps``, ``reason``,
and ``stopped_by`` when ``--time-limit`` stopped the run before its end), so that a report
written by a later invocation (``--stage report``) still names it. :func:`record` is the
``budget`` object of a run's results entry: ``steps`` (the budget trained for),
``thesis_steps`` (the run's declared budget, or the agent's default loop ``total_steps``
for ``steps=None``) and ``reason`` (text or ``None``).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

from lyajax import runs

FILE = "budget.json"
QUICK_REASON = "--quick: CPU smoke run (small networks, a few thousand env steps)"


@functools.cache
def default_steps(algo: str, env: str) -> int:
    """``total_steps`` of the loop config that ``lyajax train`` builds for ``algo`` on
    ``env`` without ``--steps`` (costly and pixel envs decided as the command line does)."""
    from lyajax import algos, builder

    return int(builder.default_configs(algo, algos.module(algo), env)["train"].total_steps)


def thesis_steps(algo: str, env: str, declared: int | None) -> int:
    """The run's budget as the experiment declares it (``None``: the loop default)."""
    return int(declared) if declared is not None else default_steps(algo, env)


def read(run_dir: Path) -> dict:
    """``budget.json`` of a run (``{}`` when absent or unreadable)."""
    try:
        saved = json.loads((Path(run_dir) / FILE).read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return saved if isinstance(saved, dict) else {}


def note_training(run_dir: Path, steps: int | None, reason: str | None, time_limit: bool) -> None:
    """After a training call on ``run_dir``: keep the override's reason (when the run was
    trained for ``steps``) and whether ``--time-limit`` stopped it before its end."""
    run_dir = Path(run_dir)
    if not (run_dir / runs.CONFIG).is_file():
        return
    config_steps = runs.read_config(run_dir).get("steps")
    saved = read(run_dir)
    if saved.get("steps") != config_steps:  # written for an earlier run in this directory
        saved = {}
    if reason is not None and steps is not None and config_steps == steps:
        saved = {"steps": steps, "reason": reason}
    stopped = time_limit and not (run_dir / runs.PARAMS).is_file()
    if not saved and not stopped:
        (run_dir / FILE).unlink(missing_ok=True)
        return
    saved = {"steps": config_steps, "reason": saved.get("reason")}
    runs.write_json(run_dir / FILE, saved | {"stopped_by": "--time-limit" if stopped else None})


def record(
    run_dir: Path, config: dict, declared: int | None, finished: bool, reached: int | None
) -> dict:
    """The ``budget`` object of a run: ``steps``, ``thesis_steps``, ``reason``.

    ``steps`` is what the run was configured to train (its ``--steps``, else the loop
    config's ``total_steps`` saved in ``config.json``, which an older library default may
    have set), so a run trained before a default changed is reported as it ran.
    """
    thesis = thesis_steps(config["algo"], config["env"], declared)
    saved_total = config.get("config", {}).get("train", {}).get("total_steps")
    steps = next((s for s in (config.get("steps"), saved_total) if s is not None), thesis)
    saved = read(run_dir)
    reason = saved.get("reason") if saved.get("steps") == config.get("steps") else None
    if reason is None and not finished and saved.get("stopped_by") == "--time-limit":
        reason = f"stopped by --time-limit at {reached} of {steps} env steps"
    return {"steps": int(steps), "thesis_steps": thesis, "reason": reason}
