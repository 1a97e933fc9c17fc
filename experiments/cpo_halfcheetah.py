"""Thesis Figs. 5-26/5-27: LCPO vs CPO at several safety thresholds on HalfCheetah-Safe (MJX).

``python -m experiments.cpo_halfcheetah [--quick]`` (its runs: ``catalog.CPO_HALFCHEETAH``).
"""

from __future__ import annotations

import sys

from experiments.catalog import CPO_HALFCHEETAH as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
