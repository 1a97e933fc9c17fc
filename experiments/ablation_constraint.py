"""Thesis Figs. 5-28/5-29: LSAC on CartPole-Safe with the safe set shrunk to |x| <= x_bar.

``python -m experiments.ablation_constraint [--quick]`` (its runs: ``catalog.ABLATION_CONSTRAINT``).
"""

from __future__ import annotations

import sys

from experiments.catalog import ABLATION_CONSTRAINT as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
