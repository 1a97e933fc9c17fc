"""Thesis Figs. 5-16/5-17: LSAC, SSAC, SAC, LPPO, SPPO, PPO on Ant-Safe (MJX).

``python -m experiments.cmdp_ant [--quick]`` (its runs: ``catalog.CMDP_ANT``).
"""

from __future__ import annotations

import sys

from experiments.catalog import CMDP_ANT as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
