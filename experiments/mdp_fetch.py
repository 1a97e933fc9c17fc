"""Thesis Fig. 5-10: LAC (value and cost Lyapunov functions) vs SAC on FetchReach.

``python -m experiments.mdp_fetch [--quick]`` (its runs: ``catalog.MDP_FETCH``).
"""

from __future__ import annotations

import sys

from experiments.catalog import MDP_FETCH as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
