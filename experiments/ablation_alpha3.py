"""LAC on the CartPole cost task over the decrease rate alpha3 (thesis section 5-5).

alpha3 in {0.1, 0.3, 0.5, 0.8, 1.0} with the value Lyapunov function, 6e5 env steps: one
swept program (``lyajax train --sweep alpha3=...``), every value x every seed vmapped.
``python -m experiments.ablation_alpha3 [--quick]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, main

ENV = "cartpole-cost"
EXPERIMENT = Experiment(
    name="ablation_alpha3",
    claim="alpha3 sets how fast the energy must decrease and strongly affects performance; "
    "too small fails to stabilise, too large can be infeasible (thesis section 5-5).",
    runs={"lac": ("lac", ENV, (), 600_000, ("alpha3=0.1,0.3,0.5,0.8,1.0",))},
    metrics=("eval/cost", "train/lagrange_multiplier"),
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
