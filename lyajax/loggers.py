"""Experiment loggers beside ``metrics.csv``: ``lyajax train --logger csv|tensorboard|wandb``.

- ``csv``: ``RUN_DIR/metrics.csv`` (:class:`lyajax.runs.MetricsLog`). Always written; the
  other loggers receive the same rows in addition.
- ``tensorboard``: event files in ``RUN_DIR/tensorboard/`` (``tensorboard --logdir RUN_DIR``),
  written by this module: TFRecord framing around hand-encoded ``Event`` protobufs, so
  TensorBoard itself need not be installed to train.
- ``wandb``: Weights & Biases, only if the ``wandb`` package is importable (it is not a
  dependency). W&B's own settings apply (``WANDB_MODE=offline``, ``WANDB_PROJECT``; the
  project defaults to ``lyajax``); the run id is kept in ``RUN_DIR/wandb-id`` so that
  ``--resume`` continues the same W&B run.

Several loggers: ``--logger tensorboard,wandb``.

**One scalar per seed and metric**: every row of ``metrics.csv`` (one seed, one evaluation)
becomes the scalars ``seed<k>/<metric>`` (e.g. ``seed3/eval/cost``; in a swept run
``sweep<p>/seed<k>/<metric>``, ``p`` = the CSV's ``sweep`` column) at step = the row's
``env_steps`` (env steps per seed, as in the CSV). One evaluation of all seeds is one
``Event`` (one W&B ``log`` call). Values are the float32 the trainer produced.

**Resume** (``--resume``): the rows after the checkpoint are computed again (bit-identically).
TensorBoard: a new event file in the same directory, starting with a ``SessionLog``
``START`` at (the last kept row's step + 1), TensorBoard's restart marker: it drops the
events at or after that step that the earlier process had already written, so no step
appears twice. W&B: the same run id; W&B ignores steps it already has (equal values).
A fresh run (``--force`` over an old run directory) removes the old event files first.
"""

from __future__ import annotations

import argparse
import difflib
import importlib.util
import json
import os
import secrets
import socket
import struct
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

NAMES = ("csv", "tensorboard", "wandb")
TB_DIR = "tensorboard"
WANDB_ID = "wandb-id"
EVENT_PREFIX = "events.out.tfevents."


# ----------------------------------------------------------------------------- choosing


def parse(spec: str) -> tuple[str, ...]:
    """``--logger`` value -> logger names (comma-separated; ``csv`` is always included).

    Raises:
        argparse.ArgumentTypeError: an unknown name (with the closest one), or ``wandb``
            when the ``wandb`` package is not importable. Raised while the command line is
            parsed, so nothing has been built or written yet (exit 2).
    """
    names = ["csv"]
    for part in str(spec).split(","):
        name = part.strip().lower()
        if name not in NAMES:
            close = difflib.get_close_matches(name, NAMES, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise argparse.ArgumentTypeError(
                f"unknown logger {part.strip()!r}{hint}; choose from {', '.join(NAMES)}"
            )
        if name == "wandb" and importlib.util.find_spec("wandb") is None:
            raise argparse.ArgumentTypeError("wandb is not installed; pip install wandb")
        if name not in names:
            names.append(name)
    return tuple(names)


class Loggers:
    """The extra loggers of a run, fed one chunk of ``metrics.csv`` rows at a time."""

    def __init__(self, backends: Sequence[Any] = ()):
        self.backends = list(backends)

    def log_chunk(self, log: Any, metrics: dict, env_steps: Sequence[int]) -> None:
        """The rows just added to ``log`` (a :class:`lyajax.runs.MetricsLog`):
        ``metrics[name]`` is ``[members, C]`` as in :meth:`~lyajax.runs.MetricsLog.append`."""
        if not self.backends:
            return
        points = getattr(log, "sweep", None)
        prefixes = [
            f"seed{seed}/" if points is None else f"sweep{points[i]}/seed{seed}/"
            for i, seed in enumerate(log.seeds)
        ]
        for j, step in enumerate(env_steps):
            scalars = {
                prefix + name: float(np.float32(value[i, j]))
                for name, value in metrics.items()
                for i, prefix in enumerate(prefixes)
            }
            for backend in self.backends:
                backend.log(int(step), scalars)

    def close(self) -> None:
        for backend in self.backends:
            backend.close()


def open_loggers(
    names: Sequence[str], run_dir: str | Path, *, resume: bool, last_step: int | None
) -> Loggers:
    """Start the loggers other than ``csv`` for ``run_dir``.

    Args:
        names: from :func:`parse`.
        resume: continue the run's earlier event files / W&B run.
        last_step: ``env_steps`` of the last row kept in ``metrics.csv`` (None: no rows).

    Raises:
        ValueError: the event directory cannot be created or written (names the path).
    """
    run_dir = Path(run_dir)
    backends: list[Any] = []
    for name in names:
        if name == "tensorboard":
            restart = (0 if last_step is None else int(last_step) + 1) if resume else None
            backends.append(EventWriter(run_dir / TB_DIR, restart_step=restart, fresh=not resume))
        elif name == "wandb":
            backends.append(_WandbLogger(run_dir, resume=resume))
        elif name != "csv":
            raise ValueError(f"unknown logger {name!r}; choose from {', '.join(NAMES)}")
    return Loggers(backends)


# ----------------------------------------------------------------------------- CRC32C


def _crc32c_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x82F63B78 if crc & 1 else crc >> 1  # reflected Castagnoli
        table.append(crc)
    return table


_CRC32C_TABLE = _crc32c_table()


def crc32c(data: bytes) -> int:
    """CRC-32C (Castagnoli), as TFRecord uses it; ``crc32c(b"123456789") == 0xE3069283``."""
    crc, table = 0xFFFFFFFF, _CRC32C_TABLE
    for byte in data:
        crc = table[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def masked_crc32c(data: bytes) -> int:
    """TFRecord's masked CRC: rotate right by 15 bits, add ``0xA282EAD8`` (mod 2^32)."""
    crc = crc32c(data)
    return (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def tfrecord(payload: bytes) -> bytes:
    """One TFRecord: uint64 length, masked CRC of it, the payload, masked CRC of it."""
    length = struct.pack("<Q", len(payload))
    return (
        length
        + struct.pack("<I", masked_crc32c(length))
        + payload
        + struct.pack("<I", masked_crc32c(payload))
    )


# ----------------------------------------------------------------------------- protobuf


def _varint(n: int) -> bytes:
    out = bytearray()
    n &= 0xFFFFFFFFFFFFFFFF  # int64 fields: negative numbers as 10-byte two's complement
    while True:
        bits, n = n & 0x7F, n >> 7
        out.append(bits | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _len_field(number: int, data: bytes) -> bytes:
    return _varint(number << 3 | 2) + _varint(len(data)) + data


def encode_event(
    wall_time: float,
    step: int,
    *,
    scalars: dict[str, float] | None = None,
    file_version: str | None = None,
    session_start: bool = False,
) -> bytes:
    """A ``tensorflow.Event``: wall_time (1, double), step (2, int64), then one of
    file_version (3, string), summary (5, ``Summary``) or session_log (7, ``SessionLog``).

    ``Summary`` = repeated value (1) of ``Value{tag (1, string), simple_value (2, float)}``;
    ``SessionLog`` = status (1, enum; START = 1).
    """
    out = b"\x09" + struct.pack("<d", wall_time) + b"\x10" + _varint(step)
    if file_version is not None:
        out += _len_field(3, file_version.encode())
    if scalars is not None:
        values = b"".join(
            _len_field(1, _len_field(1, tag.encode()) + b"\x15" + struct.pack("<f", value))
            for tag, value in scalars.items()
        )
        out += _len_field(5, values)
    if session_start:
        out += _len_field(7, b"\x08\x01")
    return out


# ----------------------------------------------------------------------------- writers


class EventWriter:
    """Scalars to a TensorBoard event file ``<logdir>/events.out.tfevents.<time>.<host>``.

    Args:
        logdir: directory of the event files (created).
        restart_step: if not None, a ``SessionLog START`` at this step follows the file
            version (a resumed run; see the module docstring).
        fresh: remove earlier event files in ``logdir`` first (a new run).

    Raises:
        ValueError: ``logdir`` cannot be created or written.
    """

    def __init__(self, logdir: str | Path, *, restart_step: int | None = None, fresh=False):
        self.logdir = Path(logdir)
        try:
            self.logdir.mkdir(parents=True, exist_ok=True)
            if fresh:
                for old in self.logdir.glob(EVENT_PREFIX + "*"):
                    old.unlink()
            base = self.logdir / f"{EVENT_PREFIX}{int(time.time())}.{socket.gethostname()}"
            path, n = base, 0
            while path.exists():  # a second writer within the same second (a quick resume)
                n += 1
                path = base.with_name(f"{base.name}.{n}")
            self._file = open(path, "xb")  # noqa: SIM115  (kept open; closed by close())
        except OSError as e:
            raise ValueError(
                f"--logger tensorboard: cannot write event files in {logdir} ({e})"
            ) from None
        self.path = path
        self._write(encode_event(time.time(), 0, file_version="brain.Event:2"))
        if restart_step is not None:
            self._write(encode_event(time.time(), restart_step, session_start=True))

    def _write(self, event: bytes) -> None:
        self._file.write(tfrecord(event))
        self._file.flush()  # TensorBoard shows each evaluation as it is written

    def log(self, step: int, scalars: dict[str, float]) -> None:
        """One ``Event`` holding every scalar of one step."""
        self._write(encode_event(time.time(), step, scalars=scalars))

    def close(self) -> None:
        self._file.close()


class _WandbLogger:
    """A W&B run per run directory (id in ``RUN_DIR/wandb-id``); config = ``config.json``."""

    def __init__(self, run_dir: Path, *, resume: bool):
        import wandb

        id_file = run_dir / WANDB_ID
        run_id = id_file.read_text().strip() if resume and id_file.is_file() else ""
        if not run_id:
            run_id = secrets.token_hex(4)
            id_file.write_text(run_id + "\n")
        config_file = run_dir / "config.json"
        config = json.loads(config_file.read_text()) if config_file.is_file() else {}
        self.run = wandb.init(
            project=os.environ.get("WANDB_PROJECT", "lyajax"),
            dir=str(run_dir),
            id=run_id,
            name=run_dir.name,
            resume="allow",
            config=config,
        )

    def log(self, step: int, scalars: dict[str, float]) -> None:
        self.run.log(scalars, step=step)

    def close(self) -> None:
        self.run.finish()
