"""Thesis Figs. 5-12/5-13: LSAC, SSAC, SAC, LPPO, SPPO, PPO on CartPole-Safe.

``python -m experiments.cmdp_cartpole [--quick]`` (its runs: ``catalog.CMDP_CARTPOLE``).
"""

from __future__ import annotations

import sys

from experiments.catalog import CMDP_CARTPOLE as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
