"""Bit-for-bit reference outputs of every algorithm (``reference_runs.py``).

``data/reference_update_<algo>.npz``: the agent state after ``init`` and one ``update`` on
a fixed synthetic batch (about 8 s of compile each; four algorithms in CI, the rest with
the heavy tests). ``data/reference_train_<algo>.npz``: the whole carry and every metric of
a tiny ``cartpole-safe`` training run (heavy: one trainer compile per algorithm). Both were
recorded on the 2-core CPU dev box (jax 0.10.2, XLA:CPU, 2026-12-16), and per machine kind
in ``data/<machine tag>/`` (``reference_runs``'s docstring); a change that is meant to leave
the numbers alone must leave every array equal on a machine with its own set, NaNs included,
and within a small tolerance elsewhere.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.lyajax import reference_runs as R


def _close(got: np.ndarray, want: np.ndarray, rtol: float) -> bool:
    """Equal, or (floats) within ``rtol`` of the reference array's largest magnitude."""
    if np.array_equal(got, want, equal_nan=True):
        return True
    if not np.issubdtype(want.dtype, np.floating):
        return False
    finite = np.isfinite(want)
    if not np.array_equal(finite, np.isfinite(got)):
        return False
    scale = float(np.max(np.abs(want[finite]), initial=0.0))
    return np.allclose(got[finite], want[finite], rtol=0.0, atol=rtol * max(scale, 1e-6))


def _compare(got: dict, path, exact: bool = True) -> None:
    with np.load(path) as ref:
        want = {k: ref[k] for k in ref.files}
    assert sorted(got) == sorted(want), set(got) ^ set(want)
    if exact:
        diff = [k for k in want if not np.array_equal(got[k], want[k], equal_nan=True)]
    else:
        diff = [k for k in want if not _close(got[k], want[k], R.FOREIGN_RTOL)]
    diff += [k for k in want if got[k].dtype != want[k].dtype or got[k].shape != want[k].shape]
    how = "bit for bit" if exact else f"within {R.FOREIGN_RTOL:g} of their scale"
    assert not diff, f"{len(diff)} arrays differ ({how}) from {path}, e.g. {sorted(diff)[:5]}"


#: In CI: one agent per shared base (SAC family, PPO family, trust region) and every
#: Lyapunov form; the rest (about 8 s of XLA compile each) with the heavy tests.
FAST = ("lac", "lsac", "lppo", "lcpo")
UPDATE_CASES = [a if a in FAST else pytest.param(a, marks=pytest.mark.heavy) for a in R.ALGOS]


@pytest.mark.parametrize("algo", UPDATE_CASES)
def test_update_matches_reference(algo):
    ref, exact = R.reference(algo, "update")
    if not exact and algo in R.FOREIGN_DISCRETE:
        pytest.skip(f"{algo}: {R.FOREIGN_DISCRETE[algo]}")
    _compare(R.run_update(algo), ref, exact)


@pytest.mark.heavy
@pytest.mark.parametrize("algo", R.ALGOS)
def test_training_run_matches_reference(algo):
    ref, exact = R.reference(algo, "train")
    if not exact:
        pytest.skip(
            f"no bit-for-bit references of machine {R.machine_tag()!r}: a training run "
            "amplifies last-bit differences (record: python -m tests.lyajax.reference_runs "
            "--machine)"
        )
    _compare(R.run(algo), ref)


def test_tolerance_of_a_foreign_machine_is_relative_to_the_arrays_scale():
    from tests.lyajax.test_reference_outputs import _close

    want = np.array([10.0, 0.001, np.nan], np.float32)
    assert _close(want.copy(), want, 1e-2)
    assert _close(want + np.float32(0.05), want, 1e-2)  # 0.05 < 1e-2 x 10, even on 0.001
    assert not _close(want + np.float32(0.2), want, 1e-2)
    assert not _close(np.array([10.0, 0.001, 1.0], np.float32), want, 1e-2)  # NaN pattern
    assert not _close(np.array([1, 2]), np.array([1, 3]), 1.0)  # integers: exact only
    import re

    import jax

    assert re.fullmatch(r"[a-z0-9.-]+-jax" + re.escape(jax.__version__), R.machine_tag())
