"""LAC on the CartPole cost task with the value, cost and N-step Lyapunov functions (thesis 5-4).

``python -m experiments.ablation_lyapunov [--quick]`` (its runs: ``catalog.ABLATION_LYAPUNOV``).
"""

from __future__ import annotations

import sys

from experiments.catalog import ABLATION_LYAPUNOV as EXPERIMENT
from experiments.learning import main

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
