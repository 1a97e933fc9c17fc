"""Thesis Figs. 5-22/5-23: LSAC, SSAC, SAC, LPPO, SPPO, PPO on Quadrotor-Safe.

Tables 5-1/5-2 settings, the library default budgets, 10 seeds.
``python -m experiments.cmdp_quadrotor [--quick]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, cmdp_runs, main

ENV = "quadrotor-safe"
EXPERIMENT = Experiment(
    name="cmdp_quadrotor",
    claim="LSAC keeps the safety cost near zero while SSAC and SPPO swing (thesis Figs. "
    "5-22, 5-23).",
    runs=cmdp_runs(ENV),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
