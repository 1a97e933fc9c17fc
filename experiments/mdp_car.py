"""Thesis section 5-1-7: LAC (value and cost Lyapunov functions) vs SAC on the Car task.

``python -m experiments.mdp_car [--quick]`` (its runs: ``catalog.MDP_CAR``).
"""

from __future__ import annotations

import sys

from experiments.catalog import MDP_CAR as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
