"""A lock file shared by benchmark processes on one GPU (``--gpu-lock FILE``).

Compiles take it shared and every run on the device exclusive (``flock``), so several
processes compile side by side while a timed run never overlaps another process's compile
or run. Compiles need the lock too because XLA:GPU autotunes while compiling: it runs
candidate kernels on the device. :func:`benchmarks.common.time_compiled` takes it; with no
``PATH`` set nothing is locked.
"""

from __future__ import annotations

import contextlib
import fcntl

#: The lock file, or ``None`` (no lock; the default).
PATH: str | None = None


@contextlib.contextmanager
def turn(shared: bool = False):
    """Hold the lock (``shared`` for compiles) for the block; a no-op without ``PATH``."""
    if PATH is None:
        yield
        return
    with open(PATH, "a") as f:
        fcntl.flock(f, fcntl.LOCK_SH if shared else fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
