"""A second stop signal during a long compiled call exits at once (``lyajax.stopping``).

The subprocess waits in a jitted ``while_loop`` of 2**31 iterations, where Python cannot
run its signal handler. The first SIGTERM must leave it running and say why it waits; the
second must end it at once with status 143 and the guard's note on what is kept.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from lyajax import stopping
from tests.cli_process import subprocess_env

SCRIPT = textwrap.dedent(
    """
    import sys
    import jax
    import jax.numpy as jnp
    from lyajax import stopping

    def spin(n):
        body = lambda c: (c[0] + 1, jnp.sin(c[1]) + 1.0)
        return jax.lax.while_loop(lambda c: c[0] < n, body, (0, 0.0))[1]

    f = jax.jit(spin)
    f(10).block_until_ready()  # compiled before the guard
    with stopping.StopGuard() as guard:
        guard.exit_note = "the checkpoint at env step 7 is kept"
        print("ready", flush=True)
        try:
            print("returned", float(f(2**31 - 1)), flush=True)
        except stopping.Stopped as e:
            print("handled", e, flush=True)
            sys.exit(e.exit_code)
    """
)


def _wait_for(path, text: str, proc, seconds: float) -> str:
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        content = path.read_text() if path.exists() else ""
        if text in content:
            return content
        assert proc.poll() is None, f"exited early ({proc.returncode}): {content}"
        time.sleep(0.05)
    raise AssertionError(f"{text!r} did not appear in {path.name} within {seconds} s")


def test_second_signal_exits_during_a_compiled_call(tmp_path):
    out, err = tmp_path / "out", tmp_path / "err"
    with open(out, "w") as fo, open(err, "w") as fe:
        proc = subprocess.Popen(
            [sys.executable, "-c", SCRIPT], stdout=fo, stderr=fe, env=subprocess_env()
        )
    try:
        _wait_for(out, "ready", proc, 120)
        time.sleep(0.5)  # inside the compiled call
        proc.send_signal(signal.SIGTERM)
        first = _wait_for(err, "send SIGTERM again to exit at once", proc, 30)
        assert "the checkpoint at env step 7 is kept" in first
        time.sleep(1.0)
        assert proc.poll() is None, "the first signal must wait for the running call"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 143
    finally:
        if proc.poll() is None:
            proc.kill()
    text = err.read_text()
    assert "SIGTERM received again before the running call returned: exiting now" in text
    assert "(status 143); the checkpoint at env step 7 is kept" in text
    assert "returned" not in out.read_text() and "handled" not in out.read_text()


def test_a_signal_handled_at_once_prints_no_notice(capsys):
    with pytest.raises(stopping.Stopped) as e, stopping.StopGuard():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # interrupted: the handler raises here
    assert e.value.exit_code == 143
    time.sleep(stopping.NOTICE_S + 0.5)  # the watcher's notice would have come by now
    assert "waiting for the running compiled call" not in capsys.readouterr().err


def test_guard_leaves_another_wakeup_fd_alone():
    r, w = os.pipe()
    os.set_blocking(w, False)
    previous = signal.set_wakeup_fd(w)
    try:
        with stopping.StopGuard() as guard:
            assert guard._pipe is None  # no watcher beside someone else's loop
            assert signal.set_wakeup_fd(w) == w  # still theirs
        assert signal.set_wakeup_fd(w) == w
    finally:
        signal.set_wakeup_fd(previous)
        os.close(r)
        os.close(w)
