"""Which registered env names the compiled env tests run (test_contract, test_gymnasium_adapter).

Every name is a ``pytest.param``; the MJX ones are marked ``slow``, and all but ``MJX_IN_CI``
are skipped unless ``LYAJAX_MJX_CONTRACT=1``: each MJX name costs several XLA programs of
more than 30 s on the 2-core CI machine, and one MJX name (plus the MJX parity tests in
tests/envs/mjx/) keeps the MJX code path covered in CI.
"""

from __future__ import annotations

import os

import pytest

import envs_jax

MJX_PREFIXES = ("halfcheetah", "half-cheetah", "ant", "fetch")
MJX_IN_CI = ("halfcheetah-safe-fast",)
SKIP_REASON = "MJX compile > 30 s on CPU; set LYAJAX_MJX_CONTRACT=1 to run"


def env_params() -> list:
    """All registered names as params, with the marks above."""
    full = os.environ.get("LYAJAX_MJX_CONTRACT") == "1"
    out = []
    for n in envs_jax.names():
        marks = []
        if n.startswith(MJX_PREFIXES):
            marks.append(pytest.mark.slow)
            if n not in MJX_IN_CI and not full:
                marks.append(pytest.mark.skip(reason=SKIP_REASON))
        out.append(pytest.param(n, marks=marks))
    return out
