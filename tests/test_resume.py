"""Honest resume: a run continues only as the run it was, checked before compiling.

Uses the tiny fake algorithm of ``test_cli`` through the real CLI path.
"""

from __future__ import annotations

import io
import json
import os
import signal
import time
import zipfile

import numpy as np
import pytest

from lyajax import checkpoints, cli, driver, runs, stopping
from tests.test_cli import fake, train  # noqa: F401  (fake is a fixture)

RESUME = ["train", "--no-progress", "--resume"]


@pytest.fixture
def stopped(fake, tmp_path):  # noqa: F811
    """A 2-seed run stopped after 2 of 6 chunks, with its checkpoint."""
    rc, out = train(tmp_path, "--seeds", "0,4", "--set", "lr=0.2", "--max-chunks", "2")
    assert rc == 0 and (out / runs.CHECKPOINT).exists()
    return out


@pytest.fixture
def no_compile(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("compiled before the checkpoint was checked")

    monkeypatch.setattr(driver, "compile_chunks", refuse)


def _edit(path, change):
    record = json.loads(path.read_text())
    change(record)
    path.write_text(json.dumps(record))


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda r: r.update(seeds=[0, 5]), "seeds was [0, 4]"),
        (lambda r: r.update(sets=["lr=0.3"]), "config.agent.lr was 0.2"),
        (lambda r: r.update(sets=["lr=0.2", "env.mass=2"]), "env_params.mass was 1.0"),
        (lambda r: r.update(chunk_evals=2), "chunk_evals was 1"),
    ],
)
def test_edited_config_is_refused(stopped, no_compile, capsys, change, field):
    """config.json edited (its own fingerprint left alone): refused, the field named."""
    _edit(stopped / runs.CONFIG, change)
    before = (stopped / runs.METRICS).read_bytes()
    assert cli.main(RESUME + [str(stopped)]) == 2
    err = capsys.readouterr().err
    assert field in err and str(stopped / runs.CONFIG) in err, err
    assert (stopped / runs.METRICS).read_bytes() == before


def test_config_and_fingerprint_edited_together_is_refused_by_the_checkpoint(
    stopped, no_compile, capsys
):
    def both(r):
        r["seeds"] = r["fingerprint"]["seeds"] = [0, 5]

    _edit(stopped / runs.CONFIG, both)
    assert cli.main(RESUME + [str(stopped)]) == 2
    err = capsys.readouterr().err
    where = f"checkpoint {stopped / runs.CHECKPOINT}"
    assert f"{where} does not match the run rebuilt from config.json: seeds" in err, err


def test_resume_keeps_the_device_count(stopped, capsys):
    assert cli.main(RESUME + [str(stopped), "--devices", "1", "--max-chunks", "1"]) == 0

    def on_two(r):
        r["devices"] = r["fingerprint"]["devices"] = 2

    _edit(stopped / runs.CONFIG, on_two)
    assert cli.main(RESUME + [str(stopped), "--devices", "1"]) == 2
    assert "was started on 2 device(s) and resumes only on 2" in capsys.readouterr().err


def test_other_versions_are_refused(stopped, no_compile, capsys, monkeypatch):
    real = runs.numeric_versions
    monkeypatch.setattr(runs, "numeric_versions", lambda: {**real(), "jax": "0.0.1"})
    assert cli.main(RESUME + [str(stopped)]) == 2
    assert "versions.jax was" in capsys.readouterr().err


@pytest.mark.parametrize("where", ["crc", "truncated", "meta"])
def test_corrupt_checkpoint_is_refused_before_compiling(stopped, no_compile, capsys, where):
    path = stopped / runs.CHECKPOINT
    data = bytearray(path.read_bytes())
    if where == "crc":  # one flipped bit inside a stored array: only the CRC can tell
        with zipfile.ZipFile(path) as z:
            info = z.getinfo("leaf_0.npy")
        off = info.header_offset
        start = off + 30 + int.from_bytes(data[off + 26 : off + 28], "little")
        start += int.from_bytes(data[off + 28 : off + 30], "little")
        data[start + info.compress_size - 1] ^= 0x01
    elif where == "truncated":
        data = data[: len(data) // 2]
    path.write_bytes(bytes(data))
    if where == "meta":
        checkpoints.save_checkpoint(path, {"x": np.zeros(3)}, {"evals_done": "two"})
    assert cli.main(RESUME + [str(stopped)]) == 2
    err = capsys.readouterr().err
    assert f"checkpoint {path}" in err and "corrupt" in err, err


def test_foreign_tree_is_refused_before_compiling(stopped, no_compile, capsys):
    path = stopped / runs.CHECKPOINT
    fingerprint = checkpoints.read_checkpoint_meta(path)["fingerprint"]
    checkpoints.save_checkpoint(
        path, {"x": np.zeros(3)}, {"evals_done": 2, "fingerprint": fingerprint}
    )
    assert cli.main(RESUME + [str(stopped)]) == 2
    assert "does not match this run's trainer state" in capsys.readouterr().err


def test_stale_temp_files_are_removed(stopped, tmp_path):
    dead = stopped / f".{runs.CHECKPOINT}.tmp999999999"  # no such process
    dead.write_bytes(b"")
    alive = stopped / f".{runs.METRICS}.tmp{os.getppid()}"  # a live process: kept
    alive.write_bytes(b"")
    assert cli.main(RESUME + [str(stopped)]) == 0
    assert not dead.exists() and alive.exists()
    assert train(tmp_path, "--force")[0] == 0  # --force removes every one
    assert not alive.exists()


def test_signal_stops_with_a_checkpoint(fake, tmp_path, capsys, monkeypatch):  # noqa: F811
    """SIGTERM raised while chunk 3 runs: checkpoint at eval 3, exit 143, resume == full."""
    assert train(tmp_path, "--seeds", "1,2", name="full")[0] == 0
    real_step = driver._Loop.step

    def step(self, final):
        real_step(self, final)
        if self.done == 3:
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(driver._Loop, "step", step)
    rc, out = train(tmp_path, "--seeds", "1,2", "--checkpoint-secs", "1e9")
    assert rc == stopping.exit_code(signal.SIGTERM) == 143
    err = capsys.readouterr().err
    assert f"stopped by SIGTERM at env step 300; checkpoint at env step 300; resume with: " \
        f"lyajax train --resume {out}" in err  # fmt: skip
    assert checkpoints.read_checkpoint_meta(out / runs.CHECKPOINT)["evals_done"] == 3
    (stopped,) = runs.read_timing(out)  # the stopped invocation's seconds are kept too
    assert stopped["stopped_by"] == "SIGTERM" and stopped["evals_done"] == 3
    assert stopped["finished"] is False and stopped["run_s"] > 0
    monkeypatch.setattr(driver._Loop, "step", real_step)
    assert cli.main(RESUME + [str(out)]) == 0
    assert [t["finished"] for t in runs.read_timing(out)] == [False, True]
    a = runs.read_metrics(tmp_path / "full" / runs.METRICS)
    b = runs.read_metrics(out / runs.METRICS)
    np.testing.assert_array_equal(a["eval/cost"], b["eval/cost"])


def test_signal_during_checkpoint_write_waits_for_it(fake, tmp_path, monkeypatch):  # noqa: F811
    """A signal arriving while the checkpoint is written: the file completes first."""
    real_save = checkpoints.save_checkpoint

    def save(path, carry, meta):
        os.kill(os.getpid(), signal.SIGUSR1)  # lands inside the critical section
        real_save(path, carry, meta)

    monkeypatch.setattr(checkpoints, "save_checkpoint", save)
    rc, out = train(tmp_path, "--checkpoint-secs", "0")
    assert rc == 138
    assert checkpoints.read_checkpoint_meta(out / runs.CHECKPOINT)["evals_done"] == 1
    assert not list(out.glob(".*tmp*"))


def test_time_limit_stops_before_the_budget(fake, tmp_path, capsys, monkeypatch):  # noqa: F811
    calls, real = [0], time.monotonic

    def clock():  # every reading of the budget's clock is 10 s later than the one before
        calls[0] += 1
        return real() + 10 * calls[0]

    monkeypatch.setattr(stopping.Budget, "clock", staticmethod(clock))
    rc, out = train(tmp_path, "--time-limit", "1e9")
    assert rc == 0 and (out / runs.PARAMS).exists()  # enough time: finished
    calls[0] = 0
    rc, out = train(tmp_path, "--time-limit", "100", name="short")
    assert rc == 0 and not (out / runs.PARAMS).exists()
    done = checkpoints.read_checkpoint_meta(out / runs.CHECKPOINT)["evals_done"]
    assert 1 <= done < 6
    assert "stopped early by --time-limit; checkpoint written" in capsys.readouterr().out


def test_divergence_without_checkpoint_says_so(fake, tmp_path, capsys):  # noqa: F811
    rc, out = train(tmp_path, "--seeds", "0-1", "--set", "nan_seed=1")
    assert rc == 1
    err = capsys.readouterr().err
    assert "no checkpoint had been written yet" in err and "env step 0" not in err


def test_resume_of_a_finished_run_trains_nothing(fake, tmp_path, capsys, monkeypatch):  # noqa: F811
    rc, out = train(tmp_path, "--seeds", "0,1")
    params = (out / runs.PARAMS).read_bytes()
    monkeypatch.setattr(driver, "compile_chunks", lambda *a, **k: pytest.fail("compiled"))
    assert cli.main(RESUME + [str(out)]) == 0
    assert "already finished; nothing to train" in capsys.readouterr().err
    with np.load(out / runs.PARAMS) as z, np.load(io.BytesIO(params)) as z0:
        np.testing.assert_array_equal(z["['w']"], z0["['w']"])


def test_missing_metrics_is_refused_before_compiling(stopped, no_compile, capsys):
    (stopped / runs.METRICS).unlink()
    assert cli.main(RESUME + [str(stopped)]) == 2
    assert f"{stopped / runs.METRICS} not found" in capsys.readouterr().err
