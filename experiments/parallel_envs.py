"""The default parallel-env loop against the thesis's single-env loop (HalfCheetah-Safe, MJX).

On the MJX tasks ``lyajax train`` collects each PPO-family update from 32 envs x 64 steps
per seed (:mod:`lyajax.train.defaults`); the thesis collects it from one env x 2048 steps.
Both keep 2048 transitions per update and the same minibatches, epochs and GAE, so at an
equal env-step budget the two loops make the same number of updates of the same size. The
SAC family's default iteration is 20 envs x 5 steps against the thesis's 1 env x 100
steps, with the same 50 gradient steps of batch 256 after it. This module trains PPO, LPPO
and SAC both ways (runs ``ppo`` / ``ppo-single``, ``lppo`` / ``lppo-single``, ``sac`` /
``sac-single``) for the comparison.

``python -m experiments.parallel_envs [--quick] [--fast-solver] [--seeds 0-3]``.
"""

from __future__ import annotations

import sys

from experiments.experiment import Experiment
from experiments.learning import main

ENV = "halfcheetah-safe"
SINGLE_ENV = ("num_envs=1", "unroll_length=2048")  # the thesis's on-policy loop
SINGLE_ENV_OFF = ("num_envs=1",)  # the thesis's off-policy loop (100 steps per iteration)

EXPERIMENT = Experiment(
    name="parallel_envs",
    claim="At an equal env-step budget the default loops (32 parallel envs x 64 steps per "
    "PPO update, 20 envs x 5 steps per SAC iteration) learn as well as the thesis's "
    "single-env loops (1 env x 2048 steps, 1 env x 100 steps): final "
    "return and safety cost within the seed spread (a property of this library, not a "
    "thesis claim).",
    runs={
        "ppo": ("ppo", ENV, (), None),
        "ppo-single": ("ppo", ENV, SINGLE_ENV, None),
        "lppo": ("lppo", ENV, (), None),
        "lppo-single": ("lppo", ENV, SINGLE_ENV, None),
        "sac": ("sac", ENV, (), None),
        "sac-single": ("sac", ENV, SINGLE_ENV_OFF, None),
    },
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
