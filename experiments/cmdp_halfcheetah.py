"""Thesis Figs. 5-18/5-19: LSAC, SSAC, SAC, LPPO, SPPO, PPO on HalfCheetah-Safe (MJX).

``python -m experiments.cmdp_halfcheetah [--quick]`` (its runs: ``catalog.CMDP_HALFCHEETAH``).
"""

from __future__ import annotations

import sys

from experiments.catalog import CMDP_HALFCHEETAH as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
