"""Thesis section 5-1-7: LAC (value and cost Lyapunov functions) vs SAC on the Car task.

Table 5-3 settings (alpha3 = 0.8 value / 0.5 cost, H_t = -1), 600-step episodes (the
thesis; the original code used 50, where the zero action collides only at step 57).
``python -m experiments.mdp_car [--quick]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, main

ENV = "car"
EXPERIMENT = Experiment(
    name="mdp_car",
    claim="LAC learns to drive the car around the obstacle at a cost comparable to SAC "
    "(thesis section 5-1-7).",
    runs={
        "lac-value": ("lac", ENV, (), None),
        "lac-cost": ("lac", ENV, ("lyapunov=cost", "alpha3=0.5"), None),
        "sac": ("sac", ENV, (), None),
    },
    metrics=("eval/cost", "eval/length"),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
