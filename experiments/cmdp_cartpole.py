"""Thesis Figs. 5-12/5-13: LSAC, SSAC, SAC, LPPO, SPPO, PPO on CartPole-Safe.

Tables 5-1/5-2 settings, the library default budgets, 10 seeds.
``python -m experiments.cmdp_cartpole [--quick] [--runs lsac,ssac]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, cmdp_runs, main

ENV = "cartpole-safe"
EXPERIMENT = Experiment(
    name="cmdp_cartpole",
    claim="LSAC converges to (almost) zero safety cost at a higher return than SSAC; SSAC "
    "fails to find a safe policy (thesis Figs. 5-12, 5-13).",
    runs=cmdp_runs(ENV),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
