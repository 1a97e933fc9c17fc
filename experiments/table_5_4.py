"""Thesis Table 5-4: death rate of LAC and SAC under an impulse on CartPole, and why ours differs.

The thesis (§5-1-9, Table 5-4) trains LAC and SAC on the CartPole cost task and pushes
the cart with one impulse F = 80..100 N; LAC's death rate is 0/0/0/5.8/27.6 % and SAC's
1.2/3.2/25.2/40.6/62.8 % at F = 80/85/90/95/100 N (500 episodes each). This script
trains both (10 seeds) and evaluates every seed's deterministic policy under

- ``thesis``: one impulse F * sign(x) at step 100 of 250, 50 episodes per seed;
- ``lacpaper``: the LAC paper code's protocol, the impulse at step 200;
- ``oneseed`` (``lac`` and ``sac`` only): the thesis-era code's protocol, 500 episodes
  of ONE trained policy (seed 0), impulse at step 100,

over forces from 0 to 300 N. Death = the env ended the episode before its time limit
(|theta| > 40 deg, the thesis text, or |x| > 10 m); the same episodes are also scored at
20 deg (the thesis-era code's threshold) from each episode's peak |theta|.

Variants (the investigation: which factor moves the LAC-vs-SAC gap):

- ``lac``/``sac``: library defaults (thesis settings), 6e5 env steps;
- ``*-3e5``: the thesis-era code's 3e5 steps (the baseline of the variants below);
- ``*-code``: the original code's networks and discount (LAC: relu 64-64, gamma 0.995,
  alpha0 2; SAC: lr 1e-4 for actor and temperature, gamma 0.995);
- ``*-20deg``: trained with the 20 deg termination of the thesis-era code;
- ``*-han2020``: the LAC paper's env (20 deg, g = 10, no force noise, terminal cost 100);
- ``lac-alpha3-0.5``: a smaller decrease rate alpha3 (does the constraint bind?);
- ``lac-lambda-free``: the multiplier not clipped to [0, 1] (upper clip 1e3);
- ``sac-matched``: SAC with LAC's tanh networks and learning rates;
- ``*-detcollect``: training data collected with the policy's mean action after the
  warm-up, as the thesis-era code did for both agents;
- ``*-han-noterm``, ``*-han-gravity``, ``*-han-noise``: the LAC paper's env with ONE of its
  three changes beyond the 20 deg termination undone (no terminal cost, g = 9.8, the
  thesis's 1 N force noise): the factor whose removal closes the gap carries it.

Usage::

    python -m experiments.table_5_4 [--variants lac,sac,...] [--stage train,eval,report]
    python -m experiments.table_5_4 --quick      # CPU smoke run (tests)

Runs go to ``runs/table_5_4/<variant>/`` (``--root``); the summary to
``experiments/results/table_5_4.{json,md,png}`` (``--results``). Every stage is
resumable: start the same command again after an interruption.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from experiments import harness
from experiments import table_5_4_report as report

ENV = "cartpole-cost"
THETA_20 = math.radians(20.0)
FORCES = (0, 80, 85, 90, 95, 100, 110, 120, 130, 140, 150, 175, 200, 250, 300)
CODE = {
    "lac": (
        "activation=relu",
        "actor_hidden=64,64",
        "lyapunov_hidden=64,64",
        "gamma=0.995",
        "alpha_init=2.0",
    ),
    "sac": ("lr_actor=1e-4", "lr_alpha=1e-4", "gamma=0.995"),
}
MATCHED_SAC = ("activation=tanh", "lr_actor=1e-4", "lr_alpha=1e-4")
HAN_ENV = "cartpole-cost-han2020"
#: The LAC paper env's changes besides the 20 deg limit, each undone alone (thesis values).
HAN_UNDO = (
    ("noterm", "env.terminal_cost=0", "LAC paper env without its terminal cost"),
    ("gravity", "env.gravity=9.8", "LAC paper env with g = 9.8"),
    ("noise", "env.force_noise=1.0", "LAC paper env with the 1 N force noise"),
)


def variants() -> dict[str, tuple]:
    """``name -> (algo, env, sets, steps, what it changes)``."""
    v: dict[str, tuple] = {}
    for algo in ("lac", "sac"):
        v[algo] = (algo, ENV, (), 600_000, "thesis settings, 6e5 steps")
        v[f"{algo}-3e5"] = (algo, ENV, (), 300_000, "3e5 steps (thesis-era code)")
        v[f"{algo}-code"] = (algo, ENV, CODE[algo], 300_000, "original code's nets/discount")
        v[f"{algo}-20deg"] = (
            algo,
            ENV,
            (f"env.theta_threshold={THETA_20}",),
            300_000,
            "trained with the 20 deg termination",
        )
        v[f"{algo}-han2020"] = (algo, HAN_ENV, (), 300_000, "LAC paper env")
    v["lac-alpha3-0.5"] = ("lac", ENV, ("alpha3=0.5",), 300_000, "alpha3 = 0.5")
    v["lac-lambda-free"] = ("lac", ENV, ("lagrange_max=1000",), 300_000, "lambda clip [0, 1e3]")
    for algo in ("lac", "sac"):
        v[f"{algo}-detcollect"] = (
            algo,
            ENV,
            ("deterministic_collection=true",),
            300_000,
            "collects with the policy mean (thesis-era code)",
        )
    v["sac-matched"] = ("sac", ENV, MATCHED_SAC, 300_000, "SAC with LAC's tanh nets and lrs")
    for algo in ("lac", "sac"):
        for tag, undo, what in HAN_UNDO:
            v[f"{algo}-han-{tag}"] = (algo, HAN_ENV, (undo,), 300_000, what)
    return v


QUICK_SETS = (
    "eval_every=1000",
    "eval_episodes=2",
    "warmup_steps=500",
    "grad_steps_per_iter=5",
    "batch_size=32",
)


def protocols(name: str, quick: bool) -> list[tuple]:
    """``(eval name, impulse step, episodes per seed, seeds or None)`` of a variant."""
    episodes = 4 if quick else 50
    out = [("thesis", 100, episodes, None), ("lacpaper", 200, episodes, None)]
    if name in ("lac", "sac"):
        out.append(("oneseed", 100, 8 if quick else 500, [0]))
    return out


def run_variant(name: str, spec: tuple, args: argparse.Namespace, stages: set) -> None:
    """Train and/or evaluate one variant."""
    algo, env, sets, steps, _ = spec
    out = args.root / name
    if "train" in stages:
        extra_sets = QUICK_SETS if args.quick else ()
        wall = harness.train(
            out,
            algo,
            env,
            (*sets, *extra_sets),
            3000 if args.quick else steps,
            "0-1" if args.quick else args.seeds,
        )
        harness.log(f"{name}: trained in {wall:.0f} s")
    if "eval" in stages:
        if not harness.has_run(out):  # e.g. not started after an earlier run was stopped
            harness.log(f"{name}: not trained, so not evaluated")
            return
        forces = (0, 100, 200) if args.quick else FORCES
        for ev, at, episodes, seeds in protocols(name, args.quick):
            conds = harness.impulse_conditions(forces, at)
            harness.evaluate(out, ev, conds, episodes, seeds)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", help="comma-separated names (default: all)")
    p.add_argument("--stage", default="train,eval,report", help="train, eval, report")
    p.add_argument("--seeds", default="0-9", help="training seeds (default 0-9)")
    p.add_argument("--root", type=Path, help="run directories (default runs/table_5_4)")
    p.add_argument("--results", type=Path, default=harness.RESULTS, help="summary folder")
    p.add_argument("--quick", action="store_true", help="tiny CPU smoke run (lac and sac)")
    args = p.parse_args(argv)
    table = variants()
    names = args.variants.split(",") if args.variants else list(table)
    if args.quick and not args.variants:
        names = ["lac", "sac"]
    unknown = [n for n in names if n not in table]
    if unknown:
        p.error(f"unknown variants {unknown}; known: {', '.join(table)}")
    stages = {s.strip() for s in args.stage.split(",")}
    args.root = args.root or Path("runs") / ("table_5_4_quick" if args.quick else "table_5_4")
    for name in names:
        if stages & {"train", "eval"}:
            run_variant(name, table[name], args, stages)
    if "report" in stages:
        stem = "table_5_4_quick" if args.quick else "table_5_4"
        paths = report.write(args.root, args.results, stem, {n: table[n] for n in table})
        harness.log(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
