"""``experiments.result_names``: result files of runs off a module's default size."""

from __future__ import annotations

from experiments.result_names import size_suffix


def test_result_names_keep_the_default_results():
    """A run off its module's default seeds or steps gets its own file name."""
    assert size_suffix([0, 1], 20_000, [0, 1], 20_000) == ""
    assert size_suffix(range(5), 100_000, [0, 1], 20_000) == "_5x100000"
    assert size_suffix([0, 1], 4000, [0, 1], 20_000) == "_2x4000"
    assert size_suffix([5, 6], 20_000, [0, 1], 20_000) == "_2x20000_seeds5-6"  # other seeds
    assert size_suffix([3, 7], 20_000, [0, 1], 20_000) == "_2x20000_seeds3_7"
    assert size_suffix([4], 20_000, [0, 1], 20_000) == "_1x20000_seeds4"


def test_the_default_budget_names_the_seeds_alone():
    """``steps=None`` (each run's own budget): the seeds are the only difference."""
    assert size_suffix(range(10), None, range(10), None) == ""
    assert size_suffix(range(4), None, range(10), None) == "_4seeds"
    assert size_suffix([4, 5, 6, 7], None, range(10), None) == "_seeds4-7"
    assert size_suffix(range(4), 5000, range(10), None) == "_4x5000"
