"""Thesis Figs. 5-28/5-29: LSAC on CartPole-Safe with the safe set shrunk to |x| <= x_bar.

x_bar in {0, 1, 2, 3, 4} m is the env's ``constraint_position`` (0 is approximated by
1e-3 m: the parameter must be positive); the safety cost starts at that position
(``safety_margin=1``). One swept program over the five values (``--sweep
env.constraint_position=...``). ``python -m experiments.ablation_constraint [--quick]``.
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, main

ENV = "cartpole-safe"
XBAR = {"0": 1e-3, "1": 1.0, "2": 2.0, "3": 3.0, "4": 4.0}
EXPERIMENT = Experiment(
    name="ablation_constraint",
    claim="As the safe set shrinks LSAC trades return for safety, and it fails (the pole "
    "falls at once) when only the origin is safe (thesis Figs. 5-28, 5-29).",
    runs={
        "lsac": (
            "lsac",
            ENV,
            ("env.safety_margin=1",),
            None,
            ("env.constraint_position=" + ",".join(f"{v:g}" for v in XBAR.values()),),
        )
    },
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
