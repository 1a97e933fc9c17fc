"""LAC on the CartPole cost task with the value, cost and N-step Lyapunov functions (thesis 5-4).

Value (alpha3 = 1.0), cost (0.8) and the sum of the next N = 5 costs (0.8), 6e5 env
steps. ``python -m experiments.ablation_lyapunov [--quick]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, main

ENV = "cartpole-cost"
EXPERIMENT = Experiment(
    name="ablation_lyapunov",
    claim="The value function as Lyapunov function performs best in general but is hard to "
    "fit; the cost converges fast but is short-sighted (thesis sections 5-4, 5-6-1).",
    runs={
        "value": ("lac", ENV, (), 600_000),
        "cost": ("lac", ENV, ("lyapunov=cost", "alpha3=0.8"), 600_000),
        "horizon-5": (
            "lac",
            ENV,
            ("lyapunov=horizon", "alpha3=0.8", "agent.horizon=5", "train.horizon=5"),
            600_000,
        ),
    },
    metrics=("eval/cost", "eval/length"),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
