"""One persistent XLA compilation cache for the whole test session.

Most of the suite's time is XLA:CPU compilation, and several tests (and the ``lyajax train``
subprocesses that tests start) compile identical programs: identical HLO, flags and jaxlib
give the same cache key, whichever process or env object built it. JAX's persistent cache
(``JAX_COMPILATION_CACHE_DIR``, read when ``jax`` is imported) lets the second of them load
the executable instead of compiling it; tracing and lowering still run, and the loaded
executable is the one the first compile produced, so no number changes.

The directory is created here, at conftest import: in the pytest process, before any test
module imports ``jax`` and before pytest-xdist starts its workers, which inherit the
variable, as do the subprocesses the tests start (they copy ``os.environ``). It is a fresh
temporary directory per pytest run, removed at the end. A ``JAX_COMPILATION_CACHE_DIR``
already set by the caller is used as is (and kept). Tests that check the cache themselves
(``test_cli.py::test_compile_cache_is_reused_across_processes``) drop the variable from
their subprocesses' environment.
"""

from __future__ import annotations

import os
import shutil
import tempfile

#: The variable JAX reads for its persistent compilation cache directory.
CACHE_ENV = "JAX_COMPILATION_CACHE_DIR"

_OWNED: str | None = None
if not os.environ.get(CACHE_ENV):
    _OWNED = tempfile.mkdtemp(prefix="lyajax-tests-xla-cache-")
    os.environ[CACHE_ENV] = _OWNED


def pytest_unconfigure(config):
    if _OWNED is not None and not hasattr(config, "workerinput"):
        shutil.rmtree(_OWNED, ignore_errors=True)
