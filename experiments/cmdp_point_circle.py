"""Thesis Figs. 5-14/5-15: LSAC, SSAC, SAC, LPPO, SPPO, PPO on Point-Circle.

``python -m experiments.cmdp_point_circle [--quick]`` (its runs: ``catalog.CMDP_POINT_CIRCLE``).
"""

from __future__ import annotations

import sys

from experiments.catalog import CMDP_POINT_CIRCLE as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
