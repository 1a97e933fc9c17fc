"""Thesis Figs. 5-26/5-27: LCPO vs CPO at several safety thresholds on HalfCheetah-Safe (MJX).

The thesis tested "different threshold settings" for CPO without listing them; the original
code's CPO configs use d = 0 and 10 (docs/notes.md §1.8), and a looser 50 is added so that
the sweep spans strict to loose. LCPO at its defaults. The library default budgets.
python -m experiments.cpo_halfcheetah [--quick].
"""

from __future__ import annotations

import sys

from experiments.learning import Experiment, main

ENV = "halfcheetah-safe"
EXPERIMENT = Experiment(
    name="cpo_halfcheetah",
    claim="LCPO keeps the safety cost low throughout training, while CPO's safety cost "
    "swings with its threshold (thesis Figs. 5-26/5-27).",
    runs={
        "lcpo": ("lcpo", ENV, (), None),
        "cpo": ("cpo", ENV, (), None, ("safety_threshold=0,10,50",)),
    },
)

if __name__ == "__main__":
    sys.exit(main(EXPERIMENT))
