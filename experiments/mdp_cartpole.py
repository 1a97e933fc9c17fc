"""Thesis Fig. 5-9: LAC (value and cost Lyapunov functions) vs SAC on the CartPole cost task.

``python -m experiments.mdp_cartpole [--quick]`` (its runs: ``catalog.MDP_CARTPOLE``).
"""

from __future__ import annotations

import sys

from experiments.catalog import MDP_CARTPOLE as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
