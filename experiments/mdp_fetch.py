"""Thesis Fig. 5-10: LAC (value and cost Lyapunov functions) vs SAC on FetchReach.

Table 5-3 settings; the MJX FetchReach with the fingers' contacts (``fetch-reach-fingers``,
the variant whose compile fits a GPU call; ``fetch-reach`` keeps every contact). Needs the
``gymnasium-robotics`` package for the robot model. The library default budget (1e6 env
steps), 10 seeds. ``python -m experiments.mdp_fetch [--quick]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, main, mdp_runs

ENV = "fetch-reach-fingers"
EXPERIMENT = Experiment(
    name="mdp_fetch",
    claim="On FetchReach LAC converges quicker than SAC with less variance, with either "
    "Lyapunov function (thesis Fig. 5-10).",
    runs=mdp_runs(ENV, alpha3_cost=0.1, steps=None),
    metrics=("eval/cost", "eval/length"),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
