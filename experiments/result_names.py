"""File names of experiment results that say when a run is off its module's default size."""

from __future__ import annotations

from collections.abc import Sequence


def size_suffix(
    seeds: Sequence[int],
    steps: int | None,
    default_seeds: Sequence[int],
    default_steps: int | None,
) -> str:
    """``""`` at the default seeds and steps, else ``"_{number of seeds}x{steps}"``, with
    ``"_seeds{first}-{last}"`` added when the seeds are not ``0 .. n-1``.

    A smaller (or larger) run then never overwrites the result of the default one, and two
    runs on different seeds never overwrite each other: ``crm_cost_quick.json`` is the
    quick default, ``crm_cost_quick_5x100000.json`` seeds 0-4 of 100 000 steps of the same
    recipe, ``reduction_lam0.1_0.1_2x100000_seeds3-4.json`` seeds 3 and 4. ``steps=None``
    is the default budget (each run's own, in the learning experiments): the name then
    carries the seeds alone, ``_4seeds`` for seeds 0-3 or ``_seeds4-7``.
    """
    seeds = list(seeds)
    if seeds == list(default_seeds) and steps == default_steps:
        return ""
    if seeds == list(range(len(seeds))):
        which = ""
    elif len(seeds) > 1 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        which = f"_seeds{seeds[0]}-{seeds[-1]}"
    else:
        which = f"_seeds{'_'.join(map(str, seeds))}"
    if steps is None:
        return which or f"_{len(seeds)}seeds"
    return f"_{len(seeds)}x{steps}{which}"
