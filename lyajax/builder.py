"""Building a trainer from names: an algorithm, an env, ``--set`` overrides and a budget.

:func:`build` returns the one trainer ``lyajax train`` compiles (and :func:`build_sweep` the
groups of a ``--sweep``) with every config it was made from; :func:`config_record` is what
``config.json`` keeps of it, enough for ``--resume``, ``lyajax eval`` and ``lyajax certify``
to rebuild the same trainer. Unknown names and fields, and out-of-range values, raise
``ValueError`` naming them, before anything is compiled.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import json
from collections.abc import Sequence
from typing import Any, NamedTuple

from lyajax import runs
from lyajax.overrides import INT32_MAX, parse_sets
from lyajax.overrides import config_fields as _fields
from lyajax.overrides import replace_fields as _replace

STEPS_FIELDS = ("total_steps", "total_env_steps", "num_steps", "steps")


class Built(NamedTuple):
    """A trainer and everything ``config.json`` records about it."""

    trainer: Any
    configs: dict  # section name -> config dataclass (e.g. {"agent": ..., "train": ...})
    spec: dict  # algo, env, family, sets, steps: enough to rebuild the same trainer


def _trainer_factory(family: str):
    """``make_train`` of ``lyajax.train.<family>`` (tests monkeypatch this)."""
    return importlib.import_module(f"lyajax.train.{family}").make_train


#: Pixel envs, whose on-policy loop default is the Atari one (``lyajax.train.defaults``).
PIXEL_ENVS = ("pong", "pong-safe")


def default_configs(algo: str, mod: Any, env_name: str) -> dict:
    """Config sections ``{"agent": ..., "train": ...}`` of an algorithm on an env.

    ``agent`` is ``mod.default_config(env_name)`` (thesis tables); ``train`` is the
    algorithm's loop config, :func:`lyajax.algos.loop_config`, with parallel envs per seed
    on the costly envs (the MJX tasks and brax envs) and the Atari loop on pixel envs.
    """
    from envs_jax.mjx import NAMES as MJX_NAMES
    from lyajax import algos

    costly = env_name in MJX_NAMES or env_name.startswith("brax:")
    pixels = env_name in PIXEL_ENVS
    train = algos.loop_config(algo, env_name, costly=costly, pixels=pixels)
    return {"agent": mod.default_config(env_name), "train": train}


_BUILT: dict[str, Built] = {}


def _assemble(algo: str, env_name: str, sets: Sequence[str], steps: int | None) -> tuple:
    """Validated ``(module, configs, env, env_params)`` of a request (see :func:`build`)."""
    import envs_jax
    from lyajax import algos

    try:
        mod = algos.module(algo)
    except ImportError:
        raise ValueError(f"algorithm {algo!r} is not implemented yet; see `lyajax list`") from None
    if env_name not in envs_jax.names():
        close = difflib.get_close_matches(env_name, envs_jax.names(), n=2)
        hint = f" (did you mean {' or '.join(close)}?)" if close else ""
        raise ValueError(
            f"unknown environment {env_name!r}{hint}; known: {', '.join(envs_jax.names())}"
        )
    configs = default_configs(algo, mod, env_name)
    changes, env_overrides = parse_sets(sets, configs)
    if steps is not None:
        if not 1 <= steps <= INT32_MAX:
            raise ValueError(f"--steps = {steps} is outside the allowed range [1, {INT32_MAX}]")
        owners = [s for s in configs for f in STEPS_FIELDS if f in _fields(configs[s])]
        if not owners:
            raise ValueError(f"{algo}: no step-budget field ({', '.join(STEPS_FIELDS)})")
        field = next(f for f in STEPS_FIELDS if f in _fields(configs[owners[0]]))
        changes[owners[0]][field] = int(steps)
    configs = {s: _replace(c, changes[s]) for s, c in configs.items()}
    env, env_params = envs_jax.make(env_name, **env_overrides)
    return mod, configs, env, env_params


def _spec(algo, env_name, family, sets, steps, env, env_params) -> dict:
    spec = {"algo": algo, "env": env_name, "family": family, "sets": list(sets), "steps": steps}
    return spec | {"max_steps": int(env.max_steps), "env_params": _env_params_record(env_params)}


def build(algo: str, env_name: str, sets: Sequence[str] = (), steps: int | None = None) -> Built:
    """Validate the request and build the (uncompiled) trainer.

    Args:
        algo: an algorithm of ``lyajax.algos.names()``.
        env_name: an env of ``envs_jax.names()``.
        sets: ``field=value`` overrides (see :func:`parse_sets`).
        steps: env steps per seed; replaces the config's step-budget field.

    Raises:
        ValueError: unknown algorithm/env/field or invalid value (before compiling).
    """
    cache_key = json.dumps([algo, env_name, list(sets), steps])
    if cache_key in _BUILT:  # same request in this process: same trainer, no recompile
        return _BUILT[cache_key]
    mod, configs, env, env_params = _assemble(algo, env_name, sets, steps)
    agent = mod.make(env.obs_size, env.action_size, configs["agent"])
    trainer = _trainer_factory(mod.FAMILY)(env, env_params, agent, configs["train"])
    spec = _spec(algo, env_name, mod.FAMILY, sets, steps, env, env_params)
    _BUILT[cache_key] = Built(trainer, configs, spec)
    return _BUILT[cache_key]


def build_sweep(
    algo: str, env_name: str, sets: Sequence[str], steps: int | None, items: Sequence[str]
) -> list[Built]:
    """One :class:`Built` per program of a ``--sweep`` grid (:mod:`lyajax.sweep`): the
    traced fields of a group are vmapped in one :class:`lyajax.sweep.SweptTrainer`; each
    combination of static values is its own group. ``spec["sweep"]`` records the grid and
    ``spec["group"]`` the group's index.

    Raises:
        ValueError: a bad item, an unknown field (did-you-mean), a field both swept and
            ``--set``, or an invalid value at any grid point (named), before compiling.
    """
    from lyajax import sweep as SW

    cache_key = json.dumps([algo, env_name, list(sets), steps, list(items)])
    if cache_key in _BUILT:
        return _BUILT[cache_key]
    grid = SW.parse_sweep(items)
    mod, configs, env, env_params = _assemble(algo, env_name, sets, steps)
    set_fields = {s.partition("=")[0].strip() for s in sets}
    both = [f for f in grid.fields if f in set_fields]
    if both:
        raise ValueError(f"--sweep {both[0]}: the field is also given with --set; keep one")
    hp_names = type(SW.hparams_of(configs["agent"], env.action_size))._fields
    kinds = SW.classify(grid, configs, env_params._fields, hp_names)
    record = SW.record(grid, kinds)
    out = []
    grid_groups = SW.groups(grid, kinds)
    for k, group in enumerate(grid_groups):
        gsets = [*sets, *group["static"]]
        # the group's program is built with its first point's values (the static fields'
        # defaults alone may be invalid together, e.g. lyapunov=cost with alpha3 = 1)
        first = [*gsets, *group["points"][0][1]]
        gmod, gconfigs, genv, gparams = _assemble(algo, env_name, first, steps)
        hps, eps = [], []
        for _, traced in group["points"]:
            try:
                _, pconfigs, _, pparams = _assemble(algo, env_name, [*gsets, *traced], steps)
            except ValueError as e:
                raise ValueError(f"--sweep point {' '.join(traced) or '(base)'}: {e}") from None
            hps.append(SW.hparams_of(pconfigs["agent"], genv.action_size))
            eps.append(pparams)
        agent = gmod.make(genv.obs_size, genv.action_size, gconfigs["agent"])
        trainer = SW.make_swept(
            _trainer_factory(gmod.FAMILY), genv, agent, gconfigs["train"], hps, eps,
            [i for i, _ in group["points"]],
        )  # fmt: skip
        spec = _spec(algo, env_name, gmod.FAMILY, sets, steps, genv, gparams)
        spec |= {"sweep": record, "group": k, "groups": len(grid_groups)}
        spec |= {"group_sets": list(group["static"])}
        out.append(Built(trainer, gconfigs, spec))
    _BUILT[cache_key] = out
    return out


def _env_params_record(params: Any) -> dict:
    """Every env parameter as JSON (float32 values round-trip exactly through repr)."""
    import numpy as np

    return {k: np.asarray(v).tolist() for k, v in params._asdict().items()}


def config_record(built: Built, seeds: Sequence[int], chunk_evals: int, devices: int = 1) -> dict:
    """What ``config.json`` holds: the rebuild spec, seeds, every config field, versions,
    and the run's fingerprint (:mod:`lyajax.fingerprint`). ``devices``: how many the seeds
    are sharded over (the seeds per device change the numbers in the last bits)."""
    tr = built.trainer
    record = {
        **built.spec,
        "seeds": list(seeds),
        "num_evals": int(tr.num_evals),
        "steps_per_eval": int(tr.steps_per_eval),
        "chunk_evals": int(chunk_evals),
        "devices": int(devices),
        "config": {s: _jsonable(_fields(c)) for s, c in built.configs.items()},
        "versions": runs.versions(),
    }
    keep = ["algo", "env", "max_steps", "env_params", "config", "seeds"]
    keep += ["num_evals", "steps_per_eval", "chunk_evals", "devices"]
    keep += [k for k in ("sweep", "group") if k in record]
    record["fingerprint"] = {k: record[k] for k in keep} | {"versions": runs.numeric_versions()}
    return record


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, tuple | list):
        return [_jsonable(v) for v in x]
    if x is None or isinstance(x, bool | int | float | str):
        return x
    if dataclasses.is_dataclass(x):
        return _jsonable(_fields(x))
    if hasattr(x, "_asdict"):
        return _jsonable(x._asdict())
    return str(x)
