"""Which registered env names the compiled env tests run (test_contract, test_gymnasium_adapter).

Every name is a ``pytest.param``; the MJX ones are marked ``slow``, and all but ``MJX_IN_CI``
are skipped unless ``LYAJAX_MJX_CONTRACT=1`` (so is ``pong``, see below): each MJX name
costs several XLA programs of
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
#: ``pong`` is ``pong-safe`` without its safety cost (same game, frames and step program):
#: its compiled checks repeat pong-safe's at ~40 s of CI, so they run with the MJX ones.
SAME_PROGRAM_AS_IN_CI = ("pong",)
SAME_REASON = "same step program as pong-safe (checked in CI); LYAJAX_MJX_CONTRACT=1 runs it"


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
        if n in SAME_PROGRAM_AS_IN_CI and not full:
            marks.append(pytest.mark.skip(reason=SAME_REASON))
        out.append(pytest.param(n, marks=marks))
    return out
