"""``lyajax.cli.main`` in a fresh process compiled with XLA:CPU's LLVM at -O0, for tests that
check process plumbing by comparing runs with each other (never for parity or learning).

:func:`subprocess_env` is the environment of such processes; :class:`CliProcess` runs
``cli.main`` calls one by one in one of them; :func:`cli_main_in_subprocess` is the
shorthand. No JAX import here: ``tests/parallel_check.py`` reads :data:`BACKEND_OPT`
before it sets up JAX.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

#: XLA:CPU's LLVM at -O0: only the backend's machine-code optimisation changes, not the HLO.
BACKEND_OPT = "--xla_backend_optimization_level=0"


def subprocess_env() -> dict:
    """Environment of the ``lyajax train`` subprocesses: CPU, and XLA:CPU's LLVM at -O0.

    These tests check process plumbing (the compile cache, signals, resume) by comparing
    runs with each other bit for bit, each compiled under the same flags; a tiny run's
    compile is most of its cost, and -O0 halves it (a fresh 2-seed SAC run: 51 s -> 21 s
    on 2 CPU cores) without touching the HLO the runs are built from.
    """
    flags = os.environ.get("XLA_FLAGS", "") + " " + BACKEND_OPT
    return {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": flags.strip()}


REPO = Path(__file__).resolve().parents[1]


class CliProcess:
    """``lyajax.cli.main`` in ONE fresh process with :func:`subprocess_env`, called from here
    one argv at a time (assertions can go between the calls): the calls share that process's
    build cache and compiled programs as they would share this one's. Its output goes to a
    temporary file, shown when the process dies."""

    CODE = (
        "import json, os, sys\n"
        "proto = os.fdopen(os.dup(1), 'w')\n"  # exit codes on the real stdout
        "os.dup2(2, 1)\n"  # everything the CLI prints: stderr
        "from lyajax import cli\n"
        "for line in sys.stdin:\n"
        "    proto.write(json.dumps(cli.main(json.loads(line))) + '\\n')\n"
        "    proto.flush()\n"
    )

    def __enter__(self):
        self.err = tempfile.TemporaryFile("w+")
        cmd = [sys.executable, "-c", self.CODE]
        pipe = subprocess.PIPE
        self.proc = subprocess.Popen(
            cmd, cwd=REPO, env=subprocess_env(), stdin=pipe, stdout=pipe, stderr=self.err, text=True
        )
        return self

    def main(self, argv: list[str]) -> int:
        """The exit code of ``cli.main(argv)`` in the process."""
        self.proc.stdin.write(json.dumps(argv) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait(timeout=60)
            self.err.seek(0)
            raise AssertionError(f"cli.main process died:\n{self.err.read()[-3000:]}")
        return json.loads(line)

    def __exit__(self, *exc):
        self.proc.stdin.close()
        try:
            self.proc.wait(timeout=60)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            self.err.close()


def cli_main_in_subprocess(argvs: list[list[str]]) -> list[int]:
    """Exit codes of ``cli.main(argv)`` for each argv in turn, in one :class:`CliProcess`."""
    with CliProcess() as proc:
        return [proc.main(argv) for argv in argvs]
