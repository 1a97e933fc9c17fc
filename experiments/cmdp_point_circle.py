"""Thesis Figs. 5-14/5-15: LSAC, SSAC, SAC, LPPO, SPPO, PPO on Point-Circle.

Tables 5-1/5-2 settings, the library default budgets, 10 seeds.
``python -m experiments.cmdp_point_circle [--quick]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, cmdp_runs, main

ENV = "point-circle"
EXPERIMENT = Experiment(
    name="cmdp_point_circle",
    claim="LSAC and LPPO converge to (almost) zero safety cost at a reasonable return; "
    "SAC and PPO stay unsafe (thesis Figs. 5-14, 5-15).",
    runs=cmdp_runs(ENV),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
