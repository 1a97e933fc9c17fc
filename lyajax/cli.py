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

Library use: :func:`build` (:mod:`lyajax.builder`, re-exported here) returns the trainer,
:func:`lyajax.driver.train_run` drives it.
The ``train`` sub-command itself (new run, resume, sweep groups) is
:mod:`lyajax.train_command`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from lyajax.builder import Built, build, build_sweep, config_record, default_configs
from lyajax.driver import DivergedError

#: ``lyajax.cli.build`` & co. stay importable from here (the README's library entry point).
__all__ = ["Built", "build", "build_sweep", "config_record", "default_configs", "main"]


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
    p.commands = sub.choices  # main() reports a sub-command's unknown options with its usage
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``lyajax``; returns the exit status (2: bad input, 1: run failed)."""
    parser = make_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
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
