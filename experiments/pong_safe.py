"""Thesis Figs. 5-20/5-21: LPPO vs PPO on Pong-Safe (return and safety cost per episode).

``python -m experiments.pong_safe [--quick]``: trains ``ppo`` and ``lppo`` on ``pong-safe``
through ``lyajax train`` (resumable, :mod:`experiments.learning`) and writes
``experiments/results/pong_safe.{json,png}``: per evaluation the mean and sd over seeds of
the deterministic evaluation's return and safety cost per episode, and of the training
episodes' return and safety cost (the thesis plots training curves).

Settings: the agents' defaults for ``pong-safe`` (Table 5-1 Pong-Safe column: 4
minibatches, entropy 0.01, lr 2.5e-4, alpha3 0.005; 4 epochs and clip 0.1 of the code's
baselines Atari PPO2; the Nature CNN of thesis §5-3-1) and the code's Atari loop (reference
notes §1.6): 8 envs x 128 steps per update, 2e7 env steps per seed (thesis §5-1-5: "the
maximum global steps is 2e7"). Evaluations: every 409 600 env steps (400 updates), 8
deterministic episodes of at most 27 000 steps (the env's ``eval_horizon``); the loop keeps
whole chunks, so a run is 48 evaluations = 19 200 updates = 19 660 800 env steps per seed.

``--quick`` is a CPU smoke run (2 seeds, 2 envs x 8 steps, 16 env steps, evaluations of 4
steps): it checks the plumbing only. On the 2-core CPU development machine (jax 0.10.2,
2026-12-16) this 2-seed program used to stall (6 of 6 tries, earlier 3 of 4: all threads
asleep, waiting for the first chunk's result, envs_jax's XLA:CPU flag set or not; 1 seed
always finished). The cause was the vmapped init: the Nature CNN's orthogonal init made
batched LAPACK QR calls, and two of them at once deadlock XLA:CPU's 2-thread intra-op pool.
``lyajax.nets.orthogonal`` now runs those QRs one seed at a time (same numbers); since then
6 of 6 tries finished (5 ``lyajax train`` runs and one ``--quick`` run of this module;
docs/pong.md). Nothing of this experiment has run on a GPU yet.
"""

from __future__ import annotations

import sys

from experiments import learning
from experiments.experiment import Experiment

ENV = "pong-safe"
STEPS = 20_000_000  # thesis §5-1-5
LOOP = ("num_envs=8", "unroll_length=128", "eval_every=409600", "eval_episodes=8")
QUICK_LOOP = (
    "num_envs=2",
    "unroll_length=8",
    "eval_every=16",
    "eval_episodes=1",
    "eval_max_steps=4",
)
METRICS = (
    "eval/return",
    "eval/safety_cost",
    "train/episode_return",
    "train/episode_safety_cost",
)
CLAIM = (
    "LPPO keeps the paddle out of the Catastrophe Zone (safety cost per episode near 0) "
    "while PPO, which ignores the constraint, keeps entering it; both learn to win points "
    "(thesis Figs. 5-20, 5-21)."
)


def experiment(quick: bool = False) -> Experiment:
    """The full experiment, or its CPU smoke version (name ``pong_safe_quick``)."""
    loop, steps = (QUICK_LOOP, 16) if quick else (LOOP, STEPS)
    runs = {algo: (algo, ENV, loop, steps) for algo in ("lppo", "ppo")}
    name, seeds = ("pong_safe_quick", "0-1") if quick else ("pong_safe", "0-9")
    return Experiment(name=name, claim=CLAIM, runs=runs, metrics=METRICS, seeds=seeds)


EXPERIMENT = experiment()
QUICK = experiment(quick=True)


def main(argv=None) -> int:
    """``learning.main`` of the full experiment; ``--quick`` runs :data:`QUICK` on 2 seeds
    instead (the generic ``--quick`` loop of ``experiments.learning`` does not fit Pong)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--quick" not in argv:
        return learning.main(EXPERIMENT, argv)
    argv.remove("--quick")
    return learning.main(QUICK, argv)


if __name__ == "__main__":
    sys.exit(main())
