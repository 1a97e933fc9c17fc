"""Thesis Fig. 5-9: LAC (value and cost Lyapunov functions) vs SAC on the CartPole cost task.

Table 5-3 settings (alpha3 = 1.0 value / 0.8 cost, H_t = -1), 6e5 env steps, 10 seeds.
``python -m experiments.mdp_cartpole [--quick]`` (see :mod:`experiments.learning`).
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, main, mdp_runs

ENV = "cartpole-cost"
EXPERIMENT = Experiment(
    name="mdp_cartpole",
    claim="LAC with the value Lyapunov function reaches the state-of-the-art cost with less "
    "variance than SAC; the cost Lyapunov function does worse (thesis Fig. 5-9).",
    runs=mdp_runs(ENV, alpha3_cost=0.8, steps=600_000),
    metrics=("eval/cost", "eval/length"),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
