"""When diverged physics stops a run: more than :data:`MAX_RATE` of a chunk's env steps.

The MJX tasks discard a diverged physics step and end its episode (``envs_jax.mjx.base``),
and the training loops count them per chunk (``train/diverged``, env steps summed over a
seed's envs). A few are harmless -- the learner never sees the exploded values -- but a
run in which more than 1 % of the steps diverge trains on a distribution cut short by its
simulator, so the driver stops it (:func:`rate_error`, called after the chunk's rows are
written, so every finished row is kept).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lyajax import metrics as M

#: Largest tolerated fraction of a chunk's env steps whose physics diverged.
MAX_RATE = 0.01


def rate_error(
    metrics: dict[str, np.ndarray],
    seeds: Sequence[int],
    env_steps: Sequence[int],
    steps_per_eval: int,
    run_dir: str | Path | None = None,
    max_rate: float = MAX_RATE,
) -> str | None:
    """The error message if some seed's chunk diverged on more than ``max_rate`` of its steps.

    Args:
        metrics: host metrics of the chunks, each ``[num_seeds, num_chunks]``
            (``lyajax.runs.flatten_metrics``); without ``train/diverged`` nothing is checked.
        seeds: the seeds, in the metrics' order.
        env_steps: ``[num_chunks]`` env steps at the end of each chunk.
        steps_per_eval: env steps per chunk and seed (summed over its envs).
        run_dir: the run's folder; its ``config.json`` names the env in the message.
        max_rate: the limit (default :data:`MAX_RATE`).

    Returns:
        ``None`` if every chunk is within the limit, else a message naming the env, the
        seed, the env step, the count and the limit (the first offending chunk and seed).
    """
    counts = metrics.get(M.DIVERGED)
    if counts is None:
        return None
    for j, steps in enumerate(env_steps):
        for i, seed in enumerate(seeds):
            n = float(counts[i, j])
            if n > max_rate * steps_per_eval:
                return (
                    f"{_env_name(run_dir)}: the physics diverged in {n:.0f} of the "
                    f"{steps_per_eval} env steps of seed {seed}'s chunk ending at env step "
                    f"{int(steps)} ({n / steps_per_eval:.1%}, limit {max_rate:.0%}); each was "
                    "discarded and its episode truncated, but a run this unstable trains on "
                    "its simulator's failures: use the env's XML-solver variant (without "
                    "'-fast') or check the env parameters"
                )
    return None


def _env_name(run_dir: str | Path | None) -> str:
    """The ``env`` of ``run_dir/config.json``, or ``"the env"`` if it cannot be read."""
    try:
        return str(json.loads((Path(run_dir) / "config.json").read_text())["env"])
    except (TypeError, OSError, ValueError, KeyError):
        return "the env"
