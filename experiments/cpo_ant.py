"""Thesis Figs. 5-24/5-25: LCPO vs CPO at several safety thresholds on Ant-Safe (MJX).

``python -m experiments.cpo_ant [--quick]`` (its runs: ``catalog.CPO_ANT``).
"""

from __future__ import annotations

import sys

from experiments.catalog import CPO_ANT as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
