"""Thesis Figs. 5-22/5-23: LSAC, SSAC, SAC, LPPO, SPPO, PPO on Quadrotor-Safe.

``python -m experiments.cmdp_quadrotor [--quick]`` (its runs: ``catalog.CMDP_QUADROTOR``).
"""

from __future__ import annotations

import sys

from experiments.catalog import CMDP_QUADROTOR as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
