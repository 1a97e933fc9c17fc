"""LAC on the CartPole cost task over the decrease rate alpha3 (thesis section 5-5).

``python -m experiments.ablation_alpha3 [--quick]`` (its runs: ``catalog.ABLATION_ALPHA3``).
"""

from __future__ import annotations

import sys

from experiments.catalog import ABLATION_ALPHA3 as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
