"""Thesis Figs. 5-18/5-19: LSAC, SSAC, SAC, LPPO, SPPO, PPO on HalfCheetah-Safe (MJX).

Tables 5-1/5-2 settings, the library default budgets (1e6 env steps), the command line's
parallel envs per seed on MJX tasks, 10 seeds. python -m experiments.cmdp_halfcheetah [--quick].
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, cmdp_runs, main

ENV = "halfcheetah-safe"
EXPERIMENT = Experiment(
    name="cmdp_halfcheetah",
    claim="LSAC and LPPO converge to (almost) zero safety cost at a reasonable return, while "
    "SAC and PPO stay unsafe and SSAC/SPPO overshoot or swing (thesis Figs. 5-18/5-19, 5-19).",
    runs=cmdp_runs(ENV),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
