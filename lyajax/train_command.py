"""``lyajax train``: a new run, ``--resume RUN_DIR``, and the groups of a ``--sweep``.

Builds through :func:`lyajax.builder.build` / :func:`lyajax.builder.build_sweep`, checks every
option before anything is written, and drives each program with
:func:`lyajax.driver.train_run` (see :mod:`lyajax.cli` for the exit statuses).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from lyajax import cli_options, loggers, runs
from lyajax.builder import Built, build, build_sweep, config_record
from lyajax.driver import COMPILE_CACHE_ENV, enable_compile_cache, train_run
from lyajax.fingerprint import check_fingerprint

TRAIN_EPILOG = (
    "exit status: 0 finished (or stopped by --max-chunks/--time-limit, with a checkpoint), "
    "2 bad input (nothing written), 1 training diverged, 130/143/138 stopped by "
    "SIGINT/SIGTERM/SIGUSR1 (checkpoint written; continue with --resume RUN_DIR)"
)


class _Job(NamedTuple):
    """One program to drive: its run directory, trainer, and config.json record."""

    run_dir: Path
    built: Built
    record: dict


def cmd_train(args: argparse.Namespace) -> int:
    """``lyajax train``: new run (``--algo/--env``, ``--out``) or ``--resume RUN_DIR``; a
    ``--sweep`` with static fields trains its groups one after the other."""
    started = time.monotonic()
    _default_out(args)
    _check_train_args(args)
    if args.compile_cache:
        enable_compile_cache(args.compile_cache)
    parent, jobs = _resume_jobs(args) if args.resume else _new_jobs(args)
    deadline = None if args.time_limit is None else started + args.time_limit
    for job in jobs:
        if not _train_job(job, args, resume=bool(args.resume), deadline=deadline):
            return 0  # stopped early (said so, with the resume command of the parent)
        if parent is not None:
            _merge_groups(parent, jobs)
    return 0


def _new_jobs(args: argparse.Namespace) -> tuple[Path | None, list[_Job]]:
    """Validate and build everything, then create the run directory (and group dirs)."""
    seeds = runs.parse_seeds(args.seeds or "0")
    runs.check_out_dir(args.out, force=args.force)  # fail before building anything
    devices = _num_devices(args.devices)
    if args.sweep and devices > 1:
        raise ValueError("--sweep runs on one device; drop --devices")
    if args.sweep:
        builts = build_sweep(args.algo, args.env, args.set, args.steps, args.sweep)
    else:
        builts = [build(args.algo, args.env, args.set, args.steps)]
    records = []
    for built in builts:
        chunk = _chunk_evals(args.chunk_evals, built.trainer.num_evals)
        _check_memory(built.trainer, seeds, devices)
        records.append(config_record(built, seeds, chunk, devices))
    run_dir = runs.prepare_run_dir(args.out, force=args.force)
    if len(builts) == 1:
        runs.write_json(run_dir / runs.CONFIG, records[0])
        return None, [_Job(run_dir, builts[0], records[0])]
    parent = {k: records[0][k] for k in ("algo", "env", "sets", "steps", "seeds", "sweep")}
    parent |= {"groups": len(builts), "versions": runs.versions()}
    runs.write_json(run_dir / runs.CONFIG, parent)
    jobs = []
    for k, (built, record) in enumerate(zip(builts, records)):
        gdir = runs.prepare_run_dir(run_dir / f"group-{k}", force=args.force)
        runs.write_json(gdir / runs.CONFIG, record)
        jobs.append(_Job(gdir, built, record))
    return run_dir, jobs


def _resume_jobs(args: argparse.Namespace) -> tuple[Path | None, list[_Job]]:
    """The run (or every group of a grouped sweep) rebuilt from config.json."""
    run_dir = Path(args.resume)
    record = runs.read_config(run_dir)
    if "group" in record or "groups" not in record:  # a plain run, or a one-program sweep
        built, fresh = _resume_build(run_dir, args)
        _check_memory(built.trainer, fresh["seeds"], fresh["devices"])
        return None, [_Job(run_dir, built, fresh)]
    jobs = []
    for k in range(int(record["groups"])):
        gdir = run_dir / f"group-{k}"
        built, fresh = _resume_build(gdir, args)
        jobs.append(_Job(gdir, built, fresh))
    return run_dir, jobs


def _train_job(job: _Job, args: argparse.Namespace, resume: bool, deadline) -> bool:
    """Drive one program; plot it when finished. Returns whether it finished."""
    from lyajax import plotting

    record, built, run_dir = job.record, job.built, job.run_dir
    if resume and (run_dir / runs.PARAMS).is_file() and not (run_dir / runs.CHECKPOINT).is_file():
        return True  # a finished group of a sweep
    desc = f"{record['algo']} {record['env']}"
    if "sweep" in record:
        desc += f" sweep of {len(record['sweep']['labels'])} points"
        desc += f", group {record['group']}" if record.get("groups", 1) > 1 else ""
    seeds, devices = record["seeds"], record["devices"]
    summary = train_run(
        run_dir,
        built.trainer,
        seeds,
        chunk_evals=record["chunk_evals"],
        resume=resume or (run_dir / runs.CHECKPOINT).is_file(),
        checkpoint_secs=args.checkpoint_secs,
        max_chunks=args.max_chunks,
        deadline=deadline,
        progress=not args.no_progress,
        desc=desc,
        devices=devices if devices > 1 else None,
        fingerprint=record["fingerprint"],
        logger=args.logger,
    )
    if summary["finished"]:  # (train_run has recorded the invocation in timing.json)
        plotting.plot_run(run_dir)
    steps = summary["evals_done"] * record["steps_per_eval"]
    saved = "checkpoint written" if (run_dir / runs.CHECKPOINT).exists() else "no chunk ran"
    top = Path(args.resume) if args.resume else Path(args.out)
    early = f" (stopped early by {summary['stopped_by']}; {saved}; resume with: "
    print(
        f"{desc}: {len(seeds)} seed(s), {steps} env steps each, "
        f"compile {summary['compile_s']:.1f} s, run {summary['run_s']:.1f} s -> {run_dir}"
        + ("" if summary["finished"] else f"{early}{runs.resume_command(top)})")
    )
    return bool(summary["finished"])


def _merge_groups(parent: Path, jobs: Sequence[_Job]) -> None:
    """The parent's ``metrics.csv``: every finished group's rows (global ``sweep`` index)."""
    import numpy as np

    tables = [runs.read_metrics(j.run_dir / runs.METRICS) for j in jobs
              if (j.run_dir / runs.METRICS).is_file()]  # fmt: skip
    names = list(tables[0])
    for t in tables[1:]:
        if list(t) != names:
            raise ValueError(f"{parent}: the groups of the sweep log different metrics")
    merged = {n: np.concatenate([t[n] for t in tables]) for n in names}
    order = np.lexsort((merged["sweep"], merged["env_steps"]))
    lead = ("seed", "env_steps", "sweep")
    rows = [",".join(str(int(merged[n][r])) if n in lead else format(merged[n][r], ".9g")
                     for n in names) for r in order]  # fmt: skip
    text = ",".join(names) + "\n" + "".join(r + "\n" for r in rows)
    runs.atomic_write(parent / runs.METRICS, lambda f: f.write(text.encode()))


#: Parent of the run directories that ``lyajax train`` names itself when ``--out`` is absent.
DEFAULT_RUNS = Path("runs")


def _default_out(args: argparse.Namespace) -> None:
    """A new run without ``--out`` goes to ``runs/<algo>-<env>-<UTC time>`` (said on stderr)."""
    if args.resume or args.out or not (args.algo and args.env):
        return
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    out, k = DEFAULT_RUNS / f"{args.algo}-{args.env}-{stamp}", 1
    while out.exists():  # two runs started in the same second get -2, -3, ...
        k += 1
        out = DEFAULT_RUNS / f"{args.algo}-{args.env}-{stamp}-{k}"
    args.out = str(out)
    print(f"run directory: {out} (no --out given)", file=sys.stderr)


def _check_train_args(args: argparse.Namespace) -> None:
    """The ``lyajax train`` options that need no build, checked before anything else."""
    if args.resume:
        given = [f"--{k}" for k in ("algo", "env", "seeds", "steps", "out") if getattr(args, k)]
        given += ["--sweep"] if args.sweep else []
        if given or args.set or args.force:
            raise ValueError(
                f"--resume takes its settings from config.json; drop {given or '--set/--force'}"
            )
    else:
        missing = [f"--{k}" for k in ("algo", "env") if not getattr(args, k)]
        if missing:
            raise ValueError(f"lyajax train needs {', '.join(missing)} (or --resume RUN_DIR)")
    if args.max_chunks is not None and args.max_chunks < 1:
        raise ValueError(f"--max-chunks = {args.max_chunks} is outside the allowed range [1, inf)")
    if args.chunk_evals < 1:
        raise ValueError(f"--chunk-evals = {args.chunk_evals} must be >= 1")
    for name in ("checkpoint_secs", "time_limit"):
        value, lo_open = getattr(args, name), name == "time_limit"
        if value is not None and not (
            math.isfinite(value) and (value > 0 or not lo_open and value == 0)
        ):
            low = "(0" if lo_open else "[0"
            raise ValueError(
                f"--{name.replace('_', '-')} = {value} is outside the allowed range {low}, inf)"
            )


def _resume_build(run_dir: Path, args: argparse.Namespace) -> tuple[Built, dict]:
    """Rebuild a run from its ``config.json``; refuse it if anything recorded differs."""
    record = runs.read_resume_config(run_dir)
    try:
        seeds = runs.parse_seeds(",".join(str(int(s)) for s in record["seeds"]))
        request = (record["algo"], record["env"], record["sets"], record["steps"])
        if "sweep" in record:
            built = build_sweep(*request, record["sweep"]["items"])[int(record["group"])]
        else:
            built = build(*request)
        devices = int(record["fingerprint"].get("devices", 1))
        fresh = config_record(built, seeds, int(record["chunk_evals"]), devices)
    except (ValueError, TypeError, AttributeError, IndexError, KeyError) as e:
        raise runs.RunDirError(f"{run_dir / runs.CONFIG} cannot be rebuilt: {e}") from None
    where = f"the fingerprint recorded in {run_dir / runs.CONFIG}"
    check_fingerprint(record["fingerprint"], fresh["fingerprint"], where)
    if args.devices is not None and _num_devices(args.devices) != devices:
        raise ValueError(
            f"--devices {args.devices}: {run_dir} was started on {devices} device(s) and "
            f"resumes only on {devices} (the seeds per device change its numbers); drop "
            "--devices"
        )
    _num_devices(str(devices))  # this machine must still have them
    return built, fresh


def _num_devices(devices: str | None) -> int:
    """``--devices`` as a count (``None``: 1; ``all``: every device), checked before
    anything is built (more than exist -> ValueError)."""
    if devices is None:
        return 1
    import jax

    from lyajax import parallel  # (import lyajax has set envs_jax's XLA flags already)

    count = parallel.parse_devices(devices) or jax.device_count()
    parallel.make_mesh(count)
    return count


def _check_memory(trainer: Any, seeds: Sequence[int], devices: int) -> None:
    """Print the trainer state's size; refuse a run it cannot fit (before writing)."""
    from lyajax import driver, memory

    _, template = driver.seed_keys_and_template(trainer, seeds)
    members = len(trainer.member_seeds(seeds)) if hasattr(trainer, "member_seeds") else len(seeds)
    print(memory.report(template, members, devices), file=sys.stderr)


def _chunk_evals(requested: int, num_evals: int) -> int:
    """The largest divisor of ``num_evals`` not above ``requested`` (no ragged last chunk)."""
    if requested < 1:
        raise ValueError(f"--chunk-evals = {requested} must be >= 1")
    if num_evals < 1:
        raise ValueError(
            f"the run has {num_evals} evaluations; --steps must be at least one evaluation period"
        )
    return max(d for d in range(1, min(requested, num_evals) + 1) if num_evals % d == 0)


def add_parser(sub: Any) -> None:
    """The ``train`` sub-command of ``lyajax`` (``sub``: the sub-parsers)."""
    t = sub.add_parser(
        "train",
        help="train one algorithm on one env over several seeds",
        description="Train one algorithm on one env over several seeds (one compiled program).",
        epilog=TRAIN_EPILOG,
    )
    t.add_argument("--algo", help="algorithm (see `lyajax list`)")
    t.add_argument("--env", help="environment (see `lyajax list`)")
    t.add_argument("--seeds", help="seeds, e.g. 0-9 or 0,3,5 (default 0)")
    t.add_argument("--steps", type=int, help="env steps per seed (default: the thesis budget)")
    t.add_argument(
        "--out", help="run directory to create (default runs/<algo>-<env>-<UTC date-time>)"
    )
    cli_options.add_repeated(
        t,
        "--set",
        "FIELD=VALUE",
        "config override, repeatable (e.g. --set alpha3=0.2, env.max_steps=100)",
    )
    cli_options.add_repeated(
        t,
        "--sweep",
        "FIELD=V1,V2,..",
        "train the grid of these values (repeatable; every combination x every seed). "
        "Agent hparams (e.g. alpha3, lr_actor) and env parameters (env.<field>) are one "
        "vmapped program; other fields (widths, lyapunov kind, loop settings) one program "
        "per value in RUN_DIR/group-<k>/. metrics.csv gets a 'sweep' column (grid index; "
        "config.json 'sweep.labels' names the points)",
    )
    t.add_argument("--resume", metavar="RUN_DIR", help="continue a stopped run")
    t.add_argument("--force", action="store_true", help="overwrite the run files in --out")
    t.add_argument(
        "--chunk-evals", type=int, default=1, help="evaluations per compiled call (default 1)"
    )
    t.add_argument(
        "--checkpoint-secs",
        type=float,
        default=60.0,
        help="min seconds between checkpoints; 0 = after every chunk (default 60)",
    )
    t.add_argument(
        "--max-chunks",
        type=int,
        help="stop after this many chunks (>= 1), with a checkpoint (resume later)",
    )
    t.add_argument(
        "--time-limit",
        type=float,
        metavar="SECONDS",
        help="wall-clock budget: stop with a checkpoint before a chunk that would not end "
        "within it (counted from the start of the command)",
    )
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument(
        "--compile-cache",
        metavar="DIR",
        default=os.environ.get(COMPILE_CACHE_ENV) or None,
        help="keep compiled programs in DIR so a later run with the same settings skips "
        f"the XLA compile (default: ${COMPILE_CACHE_ENV}, unset = off)",
    )
    t.add_argument(
        "--devices",
        default=None,
        help="shard the seeds over N devices or 'all' (default: one device); uneven seed "
        "counts are padded explicitly and the padding is dropped from the results",
    )
    t.add_argument(
        "--logger",
        type=loggers.parse,
        default="csv",
        metavar="csv|tensorboard|wandb",
        help="also log every metrics.csv row to TensorBoard (RUN_DIR/tensorboard) or W&B; "
        "comma-separated; metrics.csv is always written (default csv)",
    )
    t.set_defaults(fn=cmd_train)
