"""``lyajax train --logger``: CRC-32C, TensorBoard event files, W&B, the CLI hook.

Event files are decoded by a minimal reader written here, independently of the writer:
a bit-by-bit CRC-32C (no table), TFRecord framing, and a generic protobuf wire-format
parser with the field numbers of TensorFlow's ``event.proto`` / ``summary.proto``.
"""

from __future__ import annotations

import argparse
import struct
import sys
import types

import numpy as np
import pytest

from lyajax import cli, loggers, runs
from tests.test_cli import fake, train  # noqa: F401  (fake is a fixture)

# ----------------------------------------------------------------------------- a reader


def _crc32c_bitwise(data: bytes) -> int:
    crc = 0xFFFFFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0x82F63B78 * (crc & 1))
    return crc ^ 0xFFFFFFFF


def _unmask(masked: int) -> int:
    rot = (masked - 0xA282EAD8) & 0xFFFFFFFF
    return ((rot << 15) | (rot >> 17)) & 0xFFFFFFFF


def _records(path) -> list[bytes]:
    data, pos, out = path.read_bytes(), 0, []
    while pos < len(data):
        header = data[pos : pos + 8]
        (length,) = struct.unpack("<Q", header)
        (len_crc,) = struct.unpack("<I", data[pos + 8 : pos + 12])
        assert _unmask(len_crc) == _crc32c_bitwise(header), "length CRC"
        payload = data[pos + 12 : pos + 12 + length]
        (crc,) = struct.unpack("<I", data[pos + 12 + length : pos + 16 + length])
        assert _unmask(crc) == _crc32c_bitwise(payload), "payload CRC"
        out.append(payload)
        pos += 16 + length
    return out


def _fields(buf: bytes) -> list[tuple[int, object]]:
    """``(field number, value)`` of a protobuf message (varint, 64-bit, bytes, 32-bit)."""
    pos, out = 0, []

    def varint():
        nonlocal pos
        shift = value = 0
        while True:
            b = buf[pos]
            pos += 1
            value |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                return value

    while pos < len(buf):
        key = varint()
        number, wire = key >> 3, key & 7
        if wire == 0:
            out.append((number, varint()))
        elif wire == 1:
            out.append((number, buf[pos : pos + 8]))
            pos += 8
        elif wire == 2:
            n = varint()
            out.append((number, buf[pos : pos + n]))
            pos += n
        elif wire == 5:
            out.append((number, buf[pos : pos + 4]))
            pos += 4
        else:
            raise AssertionError(f"wire type {wire}")
    return out


def read_events(logdir) -> list[dict]:
    """Every event of every file in ``logdir`` (files in name order, as TensorBoard reads)."""
    events = []
    for path in sorted(logdir.glob("events.out.tfevents.*")):
        for payload in _records(path):
            ev: dict = {"file": path.name, "scalars": {}}
            for number, value in _fields(payload):
                if number == 1:
                    ev["wall_time"] = struct.unpack("<d", value)[0]
                elif number == 2:
                    ev["step"] = value
                elif number == 3:
                    ev["file_version"] = value.decode()
                elif number == 5:
                    for _, v in _fields(value):
                        parts = dict(_fields(v))
                        ev["scalars"][parts[1].decode()] = struct.unpack("<f", parts[2])[0]
                elif number == 7:
                    ev["session_status"] = dict(_fields(value))[1]
            events.append(ev)
    return events


def scalar_series(events, tag) -> tuple[list[int], list[float]]:
    pairs = [(e["step"], e["scalars"][tag]) for e in events if tag in e["scalars"]]
    return [p[0] for p in pairs], [p[1] for p in pairs]


# ----------------------------------------------------------------------------- CRC-32C


@pytest.mark.parametrize(
    "data, crc",
    [
        (b"", 0x00000000),
        (b"123456789", 0xE3069283),
        (b"a", 0xC1D04330),
        (bytes(32), 0x8A9136AA),  # RFC 3720 B.4: 32 bytes of zeros
        (b"\xff" * 32, 0x62A8AB43),  # 32 bytes of 0xFF
        (bytes(range(32)), 0x46DD794E),  # incrementing 0x00..0x1F
    ],
)
def test_crc32c_known_vectors(data, crc):
    assert loggers.crc32c(data) == crc
    assert _crc32c_bitwise(data) == crc  # the test's own reader agrees


def test_masked_crc_and_record_framing():
    payload = b"hello tfrecord"
    rec = loggers.tfrecord(payload)
    assert len(rec) == 8 + 4 + len(payload) + 4
    assert struct.unpack("<Q", rec[:8])[0] == len(payload)
    assert _unmask(loggers.masked_crc32c(payload)) == loggers.crc32c(payload)
    assert loggers.masked_crc32c(payload) != loggers.crc32c(payload)


# ----------------------------------------------------------------------------- event files


def test_event_writer_round_trip(tmp_path):
    w = loggers.EventWriter(tmp_path / "tb")
    w.log(100, {"seed0/eval/cost": 1.5, "seed1/eval/cost": -2.25})
    w.log(200, {"seed0/eval/cost": 0.1})
    w.log(2**40, {"big": 3.0})  # int64 steps beyond 32 bits
    w.close()
    assert w.path.name.startswith("events.out.tfevents.")
    events = read_events(tmp_path / "tb")
    assert events[0]["file_version"] == "brain.Event:2" and events[0]["step"] == 0
    assert [e["step"] for e in events[1:]] == [100, 200, 2**40]
    assert events[1]["scalars"] == {"seed0/eval/cost": 1.5, "seed1/eval/cost": -2.25}
    assert events[2]["scalars"]["seed0/eval/cost"] == np.float32(0.1)
    assert all(e["wall_time"] > 1.6e9 for e in events)


def test_restart_marker_and_fresh_start(tmp_path):
    logdir = tmp_path / "tb"
    first = loggers.EventWriter(logdir)
    first.close()
    again = loggers.EventWriter(logdir, restart_step=301)  # a resume: same dir, new file
    again.close()
    assert first.path != again.path and first.path.exists()
    events = read_events(logdir)
    start = [e for e in events if "session_status" in e]
    assert len(start) == 1 and start[0]["session_status"] == 1 and start[0]["step"] == 301
    fresh = loggers.EventWriter(logdir, fresh=True)  # a new run over an old one (--force)
    fresh.close()
    assert sorted(p.name for p in logdir.iterdir()) == [fresh.path.name]


def test_unwritable_event_dir_names_the_path(tmp_path):
    (tmp_path / "tb").write_text("a file, not a directory")
    with pytest.raises(ValueError, match=r"--logger tensorboard: cannot write event files in .*tb"):
        loggers.EventWriter(tmp_path / "tb")


# ----------------------------------------------------------------------------- choosing


def test_parse_names():
    assert loggers.parse("csv") == ("csv",)
    assert loggers.parse("tensorboard") == ("csv", "tensorboard")
    assert loggers.parse(" TensorBoard,csv,tensorboard") == ("csv", "tensorboard")
    with pytest.raises(argparse.ArgumentTypeError, match="did you mean 'tensorboard'"):
        loggers.parse("tensorbord")


def test_wandb_missing_is_named(monkeypatch):
    monkeypatch.setattr(loggers.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(argparse.ArgumentTypeError, match=r"wandb is not installed; pip install"):
        loggers.parse("tensorboard,wandb")


# ----------------------------------------------------------------------------- through the CLI


def test_cli_tensorboard_rows_equal_metrics_csv(fake, tmp_path):  # noqa: F811
    rc, out = train(tmp_path, "--seeds", "0,3", "--logger", "tensorboard")
    assert rc == 0
    table = runs.read_metrics(out / runs.METRICS)
    events = read_events(out / loggers.TB_DIR)
    for seed in (0, 3):
        rows = table["seed"] == seed
        for name in ("eval/cost", "eval/return", "train/w0"):
            steps, values = scalar_series(events, f"seed{seed}/{name}")
            np.testing.assert_array_equal(steps, table["env_steps"][rows])
            np.testing.assert_allclose(values, table[name][rows], rtol=1e-7)
    assert len(scalar_series(events, "seed0/eval/cost")[0]) == 6


def test_cli_resume_appends_with_a_restart_marker(fake, tmp_path):  # noqa: F811
    rc, out = train(tmp_path, "--seeds", "1", "--logger", "tensorboard", "--max-chunks", "2")
    assert rc == 0
    argv = ["train", "--no-progress", "--logger", "tensorboard", "--resume", str(out)]
    assert cli.main(argv) == 0
    files = sorted((out / loggers.TB_DIR).iterdir())
    assert len(files) == 2
    events = read_events(out / loggers.TB_DIR)
    start = [e for e in events if "session_status" in e]
    assert len(start) == 1 and start[0]["file"] == files[1].name and start[0]["step"] == 201
    # what TensorBoard keeps: events before the marker, then the resumed file's
    kept = [e for e in events if e["file"] == files[0].name and e.get("step", 0) < 201]
    kept += [e for e in events if e["file"] == files[1].name]
    steps, values = scalar_series(kept, "seed1/eval/cost")
    table = runs.read_metrics(out / runs.METRICS)
    np.testing.assert_array_equal(steps, table["env_steps"])
    np.testing.assert_allclose(values, table["eval/cost"], rtol=1e-7)


@pytest.mark.parametrize(
    "value, message",
    [
        ("tensorbord", "unknown logger 'tensorbord' (did you mean 'tensorboard'?)"),
        ("wandb", "wandb is not installed; pip install wandb"),
    ],
)
@pytest.mark.usefixtures("fake")
def test_cli_bad_logger_is_exit_2_before_anything(tmp_path, capsys, monkeypatch, value, message):
    monkeypatch.setattr(loggers.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(SystemExit) as e:
        train(tmp_path, "--logger", value)
    assert e.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


# ----------------------------------------------------------------------------- W&B (a stand-in)


class _FakeRun:
    def __init__(self, calls, kwargs):
        self.calls, self.kwargs = calls, kwargs
        calls.append(("init", kwargs))

    def log(self, data, step):
        self.calls.append(("log", step, dict(data)))

    def finish(self):
        self.calls.append(("finish",))


def test_wandb_logger_keeps_its_run_id_across_resume(fake, tmp_path, monkeypatch):  # noqa: F811
    calls: list = []
    stub = types.SimpleNamespace(init=lambda **kw: _FakeRun(calls, kw))
    monkeypatch.setitem(sys.modules, "wandb", stub)
    monkeypatch.setattr(loggers.importlib.util, "find_spec", lambda name: object())
    rc, out = train(tmp_path, "--seeds", "2", "--logger", "wandb", "--max-chunks", "1")
    assert rc == 0
    run_id = (out / loggers.WANDB_ID).read_text().strip()
    assert calls[0][1]["id"] == run_id and calls[0][1]["config"]["algo"] == "fake"
    assert calls[1] == ("log", 100, calls[1][2]) and "seed2/eval/cost" in calls[1][2]
    assert calls[-1] == ("finish",)
    argv = ["train", "--no-progress", "--logger", "wandb", "--resume", str(out)]
    assert cli.main(argv) == 0
    inits = [c for c in calls if c[0] == "init"]
    assert len(inits) == 2 and inits[1][1]["id"] == run_id and inits[1][1]["resume"] == "allow"
    assert [c[1] for c in calls if c[0] == "log"] == [100, 200, 300, 400, 500, 600]


def test_cli_unwritable_event_dir_is_exit_2_before_compiling(fake, tmp_path, capsys):  # noqa: F811
    rc, out = train(tmp_path, "--seeds", "0", "--max-chunks", "1")
    assert rc == 0
    (out / loggers.TB_DIR).write_text("in the way")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    argv = ["train", "--no-progress", "--logger", "tensorboard", "--resume", str(out)]
    assert cli.main(argv) == 2
    assert "cannot write event files in" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
