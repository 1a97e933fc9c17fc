"""The lyajax command line: list environments and algorithms, train, evaluate and plot runs.

``lyajax train`` builds one trainer for all seeds (``vmap``), compiles its chunked form
once, and drives it from the host: after every compiled chunk it appends the chunk's
evaluations to ``metrics.csv``, moves the progress bar, checks for NaN and (every
``--checkpoint-secs``) saves the carry so that ``lyajax train --resume RUN_DIR``
continues bit-identically. Bad input (unknown algorithm, env or config field,
out-of-range values, an unusable ``--out``) fails before anything is written or compiled
(exit 2). SIGINT, SIGTERM and SIGUSR1 stop a run with a checkpoint (exit 128 + signal
number) once the running chunk returns; a second one before it returns exits at once,
keeping the last checkpoint; divergence exits 1.

Library use: :func:`build` returns the trainer, :func:`lyajax.driver.train_run` drives it.
The ``train`` sub-command itself (new run, resume, sweep groups) is
:mod:`lyajax.train_command`.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import importlib
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from lyajax import runs
from lyajax.driver import DivergedError
from lyajax.overrides import INT32_MAX, parse_sets
from lyajax.overrides import config_fields as _fields
from lyajax.overrides import replace_fields as _replace

STEPS_FIELDS = ("total_steps", "total_env_steps", "num_steps", "steps")


class Built(NamedTuple):
    """A trainer and everything ``config.json`` records about it."""

    trainer: Any
    configs: dict  # section name -> config dataclass (e.g. {"agent": ..., "train": ...})
    spec: dict  # algo, env, family, sets, steps: enough to rebuild the same trainer


# ----------------------------------------------------------------------------- building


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


# ----------------------------------------------------------------------------- commands


def cmd_list(args: argparse.Namespace) -> int:
    """Print the environments and the algorithms with their family."""
    import envs_jax
    from lyajax import algos

    print("environments:")
    for name in envs_jax.names():
        print(f"  {name}")
    print("algorithms:")
    for name in algos.names():
        try:
            family = algos.module(name).FAMILY
        except ImportError:
            family = "not available yet"
        print(f"  {name:8s} {family}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    """``lyajax plot RUN_DIR...``: overlay runs with ±1 sd bands."""
    from lyajax import plotting

    out = args.out or Path(args.run_dirs[0]) / f"{args.metric.replace('/', '_')}.png"
    parent = next(p for p in Path(out).absolute().parents if p.exists())
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"--out {out}: {parent} is not a writable directory")
    path = plotting.plot_runs(args.run_dirs, out, metric=args.metric, labels=args.labels)
    print(f"wrote {path}")
    return 0


def make_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lyajax``."""
    p = argparse.ArgumentParser(prog="lyajax", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list environments and algorithms").set_defaults(fn=cmd_list)

    importlib.import_module("lyajax.train_command").add_parser(sub)

    pl = sub.add_parser("plot", help="overlay learning curves of run directories")
    pl.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    pl.add_argument("--metric", default="eval/cost", help="metrics.csv column (default eval/cost)")
    pl.add_argument("--labels", nargs="+", help="legend entries (default: algorithm names)")
    pl.add_argument("--out", help="image file (default RUN_DIR/<metric>.png)")
    pl.set_defaults(fn=cmd_plot)

    from lyajax.evaluation.command import add_parser as add_eval_parser

    add_eval_parser(sub)
    importlib.import_module("lyajax.certify").register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``lyajax``; returns the exit status (2: bad input, 1: run failed)."""
    args = make_parser().parse_args(argv)
    try:
        return args.fn(args)
    except (ValueError, FileExistsError) as e:
        print(f"lyajax {args.command}: error: {e}", file=sys.stderr)
        return 2
    except DivergedError as e:
        print(f"lyajax {args.command}: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as e:  # a signal: the driver has checkpointed and said so
        return getattr(e, "exit_code", 130)


if __name__ == "__main__":
    sys.exit(main())
