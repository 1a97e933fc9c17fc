"""Signals against a real run: SIGTERM, SIGINT and SIGKILL, then ``--resume``.

A tiny SAC run on cartpole-cost (2 seeds, 20 chunks) in a subprocess gets the signal once
its metrics show two finished chunks. It must stop with the documented exit status, a
checkpoint and the resume command (SIGKILL: with whatever checkpoint it had), and the
resumed run must equal the uninterrupted one bit for bit. The subprocesses share a
compile cache, so only the first one compiles (XLA:CPU's LLVM at -O0 for all of them,
``tests.cli_process.subprocess_env``: about 20 s on 2 CPU cores instead of 50 s). SIGUSR1 takes
the same path as SIGTERM; ``test_resume`` checks it in-process.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from lyajax import runs
from tests.cli_process import subprocess_env
from tests.test_cli import TINY

STEPS = ["--steps", "10000", "--seeds", "0,1"]  # 20 chunks of 500 steps
EXPECTED = {signal.SIGTERM: 143, signal.SIGINT: 130, signal.SIGKILL: -9}


def _train(cache, *extra):
    cmd = [sys.executable, "-m", "lyajax.cli", "train", "--no-progress"]
    return cmd + ["--compile-cache", str(cache), *extra]


def _rows(path) -> int:
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except OSError:
        return 0


def _interrupt(cmd, out, sig, env, chunks=2) -> tuple[int, str]:
    """Start ``cmd``, send ``sig`` once ``chunks`` chunks (2 rows each) are in metrics.csv."""
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.monotonic()
    while _rows(out / runs.METRICS) < 2 * chunks and proc.poll() is None:
        assert time.monotonic() - t0 < 240, "the run did not start"
        time.sleep(0.005)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=240)
    return proc.returncode, err.decode()


def _same_run(a, b) -> None:
    ta, tb = runs.read_metrics(a / runs.METRICS), runs.read_metrics(b / runs.METRICS)
    assert ta.keys() == tb.keys()
    for k in ta:
        np.testing.assert_array_equal(ta[k], tb[k], err_msg=k)
    with np.load(a / runs.PARAMS) as za, np.load(b / runs.PARAMS) as zb:
        assert za.files == zb.files
        for f in za.files:
            np.testing.assert_array_equal(za[f], zb[f], err_msg=f)


@pytest.mark.slow
def test_signals_then_resume_equal_the_uninterrupted_run(tmp_path):
    _signals_then_resume(tmp_path, rounds=1)


@pytest.mark.heavy
def test_signals_at_random_chunks_five_times_each(tmp_path):
    _signals_then_resume(tmp_path, rounds=5)


def _signals_then_resume(tmp_path, rounds: int) -> None:
    """Each signal ``rounds`` times (after chunk 2, then at random chunks 1-15)."""
    rng = np.random.default_rng(0)
    env = subprocess_env()
    cache = tmp_path / "xla"
    base = ["--algo", "sac", "--env", "cartpole-cost", *STEPS, *TINY]
    full = tmp_path / "full"
    done = subprocess.run(_train(cache, *base, "--out", str(full)), env=env, capture_output=True)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    for (sig, code), k in [(item, k) for item in EXPECTED.items() for k in range(rounds)]:
        chunks = 2 if k == 0 else int(rng.integers(1, 16))
        out = tmp_path / f"{sig.name}-{k}"
        # SIGKILL cannot be caught: only the checkpoints written so far survive it
        secs = "0" if sig == signal.SIGKILL else "1e9"
        cmd = _train(cache, *base, "--out", str(out), "--checkpoint-secs", secs)
        rc, err = _interrupt(cmd, out, sig, env, chunks)
        assert rc == code, err[-2000:]
        assert (out / runs.CHECKPOINT).exists() and not (out / runs.PARAMS).exists()
        if sig != signal.SIGKILL:
            assert f"stopped by {sig.name} at env step" in err, err[-2000:]
            assert f"resume with: lyajax train --resume {out}" in err
        assert not list(out.glob(".*tmp*")) or sig == signal.SIGKILL
        resumed = subprocess.run(_train(cache, "--resume", str(out)), env=env, capture_output=True)
        assert resumed.returncode == 0, resumed.stderr.decode()[-2000:]
        _same_run(full, out)
