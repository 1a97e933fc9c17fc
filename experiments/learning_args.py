"""Command line of the learning-curve experiment modules (:func:`experiments.learning.main`).

Beyond the labels, seeds, folders and stages: ``--steps N`` replaces every selected run's
thesis budget and needs ``--budget-reason TEXT``, which the results record
(:mod:`experiments.budgets`). ``--fast-solver`` trains every selected run on its MJX task's
``-fast`` solver variant (``halfcheetah-safe`` -> ``halfcheetah-safe-fast``; results
``<name>_fast.*``), refused for a run whose env has no such variant.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from experiments import harness
from experiments.experiment import Experiment


def parser(exp: Experiment) -> argparse.ArgumentParser:
    """The command line of an experiment module."""
    p = argparse.ArgumentParser(description=f"{exp.name}: {exp.claim}")
    p.add_argument("--runs", help=f"comma-separated labels (default all: {', '.join(exp.runs)})")
    p.add_argument("--seeds", default=exp.seeds, help=f"training seeds (default {exp.seeds})")
    p.add_argument("--root", type=Path, help="run directories (default runs/<results name>)")
    p.add_argument("--results", type=Path, default=harness.RESULTS, help="summary folder")
    p.add_argument("--quick", action="store_true", help="tiny CPU smoke run")
    p.add_argument("--stage", default="train,report", help="train, report")
    p.add_argument(
        "--time-limit",
        type=float,
        metavar="SECONDS",
        help="stop training (with checkpoints) after this many seconds; report what exists",
    )
    p.add_argument(
        "--steps",
        type=int,
        metavar="N",
        help="env steps per seed of every selected run instead of its thesis budget "
        "(needs --budget-reason)",
    )
    p.add_argument(
        "--budget-reason",
        metavar="TEXT",
        help="why --steps leaves the thesis budget (written to the results JSON and table)",
    )
    p.add_argument(
        "--fast-solver",
        action="store_true",
        help="train every selected MJX run on its -fast solver variant (ENV-fast); "
        "results <name>_fast.*",
    )
    return p


def fast_variant(env: str) -> str | None:
    """The ``-fast`` solver variant of an MJX task (``None`` when it has none)."""
    from envs_jax.mjx import NAMES

    name = env if env.endswith("-fast") else f"{env}-fast"
    return name if name in NAMES else None


def parse(exp: Experiment, argv=None) -> argparse.Namespace:
    """Parsed and checked arguments (``SystemExit`` with a message on bad ones)."""
    p = parser(exp)
    args = p.parse_args(argv)
    args.labels = args.runs.split(",") if args.runs else list(exp.runs)
    unknown = [x for x in args.labels if x not in exp.runs]
    if unknown:
        p.error(f"unknown runs {unknown}; known: {', '.join(exp.runs)}")
    if args.steps is not None and not args.budget_reason:
        p.error("--steps needs --budget-reason TEXT (why the thesis budget is not used)")
    if args.steps is not None and args.steps < 1:
        p.error(f"--steps must be >= 1, got {args.steps}")
    if args.fast_solver:
        envs = {exp.runs[x][1] for x in args.labels}
        lacking = sorted(e for e in envs if fast_variant(e) is None)
        if lacking:
            p.error(f"--fast-solver: no -fast variant of {', '.join(lacking)}")
    if args.budget_reason and args.steps is None:
        p.error("--budget-reason goes with --steps")
    return args
