"""Avoid an XLA:CPU deadlock of batched LAPACK calls (README "Known problems").

On XLA:CPU (jaxlib 0.10.2) a program in which two batched LAPACK custom calls can run at the
same time -- e.g. the batched Cholesky of MJX's constraint solver, vmapped over envs, in the
reset and in the step of one program -- sometimes blocks forever: both calls wait in
``ParallelBatchMap`` -> ``absl::BlockingCounter::Wait`` while every intra-op worker sleeps
(gdb, December 2026). A 1024-env reset + step of ``halfcheetah-safe-fast`` repeated in a loop
hung within 20 s in 7 of 7 runs; with XLA's concurrency-optimized scheduler off it ran
40-100 s (300-880 iterations) in 8 of 8 runs without a hang. So :func:`apply` turns that scheduler
off through ``XLA_FLAGS``, which XLA reads when it creates its CPU client: importing
``envs_jax`` calls it, before any computation. The flag touches only XLA:CPU's instruction
schedule (numbers are unchanged, see the test) and never GPU programs.

The option exists in jaxlib 0.10.2 and 0.11.2 (checked in their ``libjax_common.so``); XLA
aborts on unknown ``XLA_FLAGS``, so a jaxlib that drops it needs this module updated.
``LYAJAX_KEEP_XLA_FLAGS=1`` leaves ``XLA_FLAGS`` alone; an explicit
``--xla_cpu_enable_concurrency_optimized_scheduler=...`` in ``XLA_FLAGS`` always wins.
"""

from __future__ import annotations

import os
import warnings

OPTION = "--xla_cpu_enable_concurrency_optimized_scheduler"
FLAG = f"{OPTION}=false"
OPT_OUT = "LYAJAX_KEEP_XLA_FLAGS"


def apply() -> bool:
    """Add :data:`FLAG` to ``XLA_FLAGS`` (once; see the module docstring).

    Returns:
        True if ``XLA_FLAGS`` now holds the flag (or the user's own setting of the option),
        False if the user opted out with ``LYAJAX_KEEP_XLA_FLAGS=1``. Warns if JAX's CPU
        backend is already the default and created, since XLA then never reads the new value.
    """
    if os.environ.get(OPT_OUT) == "1":
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    if OPTION in flags:
        return True
    os.environ["XLA_FLAGS"] = f"{flags} {FLAG}".strip()
    if _cpu_backend_exists():
        warnings.warn(
            f"envs_jax: JAX's backends were created before envs_jax was imported, so "
            f"{FLAG} (which avoids an XLA:CPU hang of batched LAPACK calls, e.g. vmapped "
            f"MJX envs on CPU) does not take effect; set XLA_FLAGS={FLAG} before the first "
            f"JAX computation, or set {OPT_OUT}=1 to silence this",
            RuntimeWarning,
            stacklevel=3,
        )
    return True


def _cpu_backend_exists() -> bool:
    """Whether JAX already created its backends and computes on the CPU."""
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - jax always has it in the pinned versions
        return False
    if not xla_bridge.backends_are_initialized():
        return False
    import jax

    return jax.default_backend() == "cpu"
