"""Thesis Fig. 5-11: LAC (value and cost Lyapunov functions) vs SAC on the Quadrotor cost task.

Table 5-3 settings (alpha3 = 0.1 value / 0.2 cost, H_t = -6); the library default budget.
Known limit: the helix cannot be tracked for the full 2000 steps with the thesis action
bounds (README "Environments"). ``python -m experiments.mdp_quadrotor [--quick]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, main, mdp_runs

ENV = "quadrotor-cost"
EXPERIMENT = Experiment(
    name="mdp_quadrotor",
    claim="LAC reaches the state-of-the-art cost on the Quadrotor, with the value or the cost "
    "Lyapunov function (thesis Fig. 5-11).",
    runs=mdp_runs(ENV, alpha3_cost=0.2, steps=None),
    metrics=("eval/cost", "eval/length"),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
