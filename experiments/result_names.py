"""File names of experiment results that say when a run is off its module's default size."""

from __future__ import annotations

from collections.abc import Sequence


def size_suffix(
    seeds: Sequence[int], steps: int, default_seeds: Sequence[int], default_steps: int
) -> str:
    """``""`` at the default seeds and steps, else ``"_{number of seeds}x{steps}"``.

    A smaller (or larger) run then never overwrites the result of the default one:
    ``crm_cost_quick.json`` is the quick default, ``crm_cost_quick_5x100000.json`` five
    seeds of 100 000 steps of the same recipe.
    """
    if list(seeds) == list(default_seeds) and steps == default_steps:
        return ""
    return f"_{len(seeds)}x{steps}"
