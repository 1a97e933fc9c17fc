"""Thesis section 5-1-7: LAC (value and cost Lyapunov functions) vs SAC on the Car task.

Table 5-3 settings (alpha3 = 0.8 value / 0.5 cost, H_t = -1), 600-step episodes (the
thesis; the original code used 50, where the zero action collides only at step 57).
``python -m experiments.mdp_car [--quick]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, main, mdp_runs

ENV = "car"
EXPERIMENT = Experiment(
    name="mdp_car",
    claim="LAC learns to drive the car around the obstacle at a cost comparable to SAC "
    "(thesis section 5-1-7).",
    runs=mdp_runs(ENV, alpha3_cost=0.5, steps=None),
    metrics=("eval/cost", "eval/length"),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
