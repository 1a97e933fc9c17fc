"""Thesis Fig. 5-11: LAC (value and cost Lyapunov functions) vs SAC on the Quadrotor cost task.

``python -m experiments.mdp_quadrotor [--quick]`` (its runs: ``catalog.MDP_QUADROTOR``).
"""

from __future__ import annotations

import sys

from experiments.catalog import MDP_QUADROTOR as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
