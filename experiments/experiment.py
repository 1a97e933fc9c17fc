"""One figure group of the learning-curve experiments (:mod:`experiments.learning`)."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One figure group.

    Attributes:
        name: file stem of the results.
        claim: the thesis's claim, one sentence.
        runs: ``label -> (algo, env, --set items, env steps per seed or None)``, or with
            a fifth element, ``--sweep`` items: the run is one swept program
            (:mod:`lyajax.sweep`) and each grid point is reported as ``label point``.
        metrics: ``metrics.csv`` columns of the figure (e.g. ``eval/return``).
        seeds: the training seeds unless ``--seeds`` says otherwise (the thesis's 10).
        shared: ``label -> "module/label"`` for runs that are another module's run with the
            same declaration (``ablation_lyapunov``'s value critic is ``mdp_cartpole``'s
            ``lac-value``): trained once, in that module's folder, and reported by both.
    """

    name: str
    claim: str
    runs: dict
    metrics: tuple = ("eval/return", "eval/safety_cost")
    seeds: str = "0-9"
    shared: dict = dataclasses.field(default_factory=dict)
