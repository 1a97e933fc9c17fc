"""Bit-for-bit reference outputs of every algorithm (``reference_runs.py``).

``data/reference_update_<algo>.npz``: the agent state after ``init`` and one ``update`` on
a fixed synthetic batch (about 8 s of compile each; four algorithms in CI, the rest with
the heavy tests). ``data/reference_train_<algo>.npz``: the whole carry and every metric of
a tiny ``cartpole-safe`` training run (heavy: one trainer compile per algorithm). Both were
recorded on the 2-core CPU dev box (jax 0.10.2, XLA:CPU, 2026-12-16); a change that is
meant to leave the numbers alone must leave every array equal, NaNs included.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.lyajax import reference_runs as R


def _compare(got: dict, path) -> None:
    with np.load(path) as ref:
        want = {k: ref[k] for k in ref.files}
    assert sorted(got) == sorted(want), set(got) ^ set(want)
    diff = [k for k in want if not np.array_equal(got[k], want[k], equal_nan=True)]
    diff += [k for k in want if got[k].dtype != want[k].dtype or got[k].shape != want[k].shape]
    assert not diff, f"{len(diff)} arrays differ from {path.name}, e.g. {sorted(diff)[:5]}"


#: In CI: one agent per shared base (SAC family, PPO family, trust region) and every
#: Lyapunov form; the rest (about 8 s of XLA compile each) with the heavy tests.
FAST = ("lac", "lsac", "lppo", "lcpo")
UPDATE_CASES = [a if a in FAST else pytest.param(a, marks=pytest.mark.heavy) for a in R.ALGOS]


@pytest.mark.parametrize("algo", UPDATE_CASES)
def test_update_matches_reference(algo):
    _compare(R.run_update(algo), R.path(algo, "update"))


@pytest.mark.heavy
@pytest.mark.parametrize("algo", R.ALGOS)
def test_training_run_matches_reference(algo):
    _compare(R.run(algo), R.path(algo, "train"))
