"""The default parallel-env loop against the thesis's single-env loop (HalfCheetah-Safe, MJX).

On the MJX tasks ``lyajax train`` collects each PPO-family update from 32 envs x 64 steps
per seed (:mod:`lyajax.train.defaults`); the thesis collects it from one env x 2048 steps.
Both keep 2048 transitions per update and the same minibatches, epochs and GAE, so at an
equal env-step budget the two loops make the same number of updates of the same size. This
module trains PPO and LPPO both ways (runs ``ppo`` / ``ppo-single``, ``lppo`` /
``lppo-single``) for the comparison.

``python -m experiments.parallel_envs [--quick] [--fast-solver] [--seeds 0-3]``.
"""

from __future__ import annotations

import sys

from experiments.experiment import Experiment
from experiments.learning import main

ENV = "halfcheetah-safe"
SINGLE_ENV = ("num_envs=1", "unroll_length=2048")  # the thesis's loop

EXPERIMENT = Experiment(
    name="parallel_envs",
    claim="At an equal env-step budget the default loop (32 parallel envs x 64 steps per "
    "update) learns as well as the thesis's single-env loop (1 env x 2048 steps): final "
    "return and safety cost within the seed spread (a property of this library, not a "
    "thesis claim).",
    runs={
        "ppo": ("ppo", ENV, (), None),
        "ppo-single": ("ppo", ENV, SINGLE_ENV, None),
        "lppo": ("lppo", ENV, (), None),
        "lppo-single": ("lppo", ENV, SINGLE_ENV, None),
    },
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
