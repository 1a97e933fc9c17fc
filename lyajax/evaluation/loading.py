"""A run directory's trained policies and the env to evaluate them on.

``lyajax train`` writes ``config.json`` first, ``checkpoint.npz`` while training and
``params.npz`` (the final agent state of every seed) when it finishes. Loading rebuilds
the same trainer from ``config.json`` (algorithm, env, ``--set`` items, budget) to get
the agent and the exact tree structure of its state, then reads the arrays into that
structure, checking every leaf's shape and dtype. Nothing in the run directory is
written or deleted.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from lyajax import checkpoints, runs

REQUIRED = ("algo", "env", "sets", "steps", "seeds")


class LoadedRun(NamedTuple):
    """What an evaluation needs from a run directory.

    Attributes:
        record: ``config.json``.
        agent: the rebuilt :class:`lyajax.types.Agent` (its ``act`` is evaluated).
        states: the agent states of the selected seeds, stacked ``[S, ...]``.
        seeds: the selected seeds.
        source: ``"params.npz"`` or ``"checkpoint.npz (env step N)"``.
        env: the env to evaluate on (wrapped in its TimeLimit).
        env_params: its params (the run's env overrides, then the evaluation's).
        env_name: its registry name.
    """

    record: dict
    agent: Any
    states: Any
    seeds: list
    source: str
    env: Any
    env_params: Any
    env_name: str


def read_record(run_dir: Path) -> dict:
    """``config.json`` with the keys an evaluation needs (``RunDirError`` naming a missing one)."""
    record = runs.read_config(run_dir)
    if "sweep" in record:
        raise ValueError(
            f"{run_dir} is a --sweep run ({len(record['sweep']['labels'])} grid points); "
            "lyajax eval takes runs of one setting: train the point to evaluate on its own "
            "(--set FIELD=VALUE)"
        )
    missing = [k for k in REQUIRED if k not in record]
    if missing:
        raise runs.RunDirError(
            f"{run_dir / runs.CONFIG} lacks {', '.join(missing)}: not written by lyajax train"
        )
    return record


def eval_env(record: dict, configs: dict, env_name: str | None, env_sets: Sequence[str]):
    """``(env, params, name)``: the run's env (or ``env_name``) with both sets of overrides.

    The run's own ``--set env.*`` items apply first (only when evaluating on the run's
    env), then ``env_sets`` (``field=value``).
    """
    import envs_jax
    from lyajax.overrides import parse_sets

    name = env_name or record["env"]
    overrides = parse_sets(record["sets"], configs)[1] if name == record["env"] else {}
    overrides.update(parse_sets([f"env.{s}" for s in env_sets], configs)[1])
    return (*envs_jax.make(name, **overrides), name)


def _select(record: dict, seeds: Sequence[int] | None) -> tuple[list, list]:
    all_seeds = list(record["seeds"])
    if seeds is None:
        return all_seeds, list(range(len(all_seeds)))
    unknown = [s for s in seeds if s not in all_seeds]
    if unknown:
        raise ValueError(f"--seeds {unknown}: not trained in this run; its seeds: {all_seeds}")
    return list(seeds), [all_seeds.index(s) for s in seeds]


def load_run(
    run_dir: str | Path,
    *,
    checkpoint: bool = False,
    seeds: Sequence[int] | None = None,
    env_name: str | None = None,
    env_sets: Sequence[str] = (),
) -> LoadedRun:
    """Load the trained policies of ``run_dir`` (see the module docstring).

    Args:
        checkpoint: read the latest ``checkpoint.npz`` instead of the final ``params.npz``
            (e.g. for a run that is still training).
        seeds: evaluate only these of the run's seeds (default: all).
        env_name: evaluate on this env instead of the run's (same observation and action
            sizes required).
        env_sets: env parameter overrides ``field=value`` for the evaluation.

    Raises:
        runs.RunDirError: no run directory, no/corrupt params, mismatched shapes.
        ValueError: unknown seeds, an env of other sizes, unknown env fields.
    """
    from lyajax import algos, builder, driver

    run_dir = Path(run_dir)
    record = read_record(run_dir)
    chosen, index = _select(record, seeds)
    built = builder.build(record["algo"], record["env"], record["sets"], record["steps"])
    train_env = eval_env(record, built.configs, None, ())[0]
    env, params, name = eval_env(record, built.configs, env_name, env_sets)
    sizes = (train_env.obs_size, train_env.action_size), (env.obs_size, env.action_size)
    if sizes[0] != sizes[1]:
        raise ValueError(
            f"--env {name}: observation/action sizes {sizes[1]} differ from the run's "
            f"{record['env']} {sizes[0]}"
        )
    agent = algos.module(record["algo"]).make(*sizes[0], built.configs["agent"])
    keys = jax.vmap(jax.random.key)(jnp.arange(len(record["seeds"]), dtype=jnp.uint32))
    template = jax.eval_shape(jax.vmap(built.trainer.init), keys)
    if checkpoint:
        carry, meta = checkpoints.load_checkpoint(run_dir / runs.CHECKPOINT, template)
        states = driver._agent_state(carry)
        source = (
            f"{runs.CHECKPOINT} (env step {int(meta['evals_done']) * built.trainer.steps_per_eval})"
        )
    else:
        states = checkpoints.read_params(run_dir / runs.PARAMS, driver._agent_state(template))
        source = runs.PARAMS
    states = jax.tree.map(lambda x: x[np.asarray(index)], states)
    return LoadedRun(record, agent, states, chosen, source, env, params, name)
