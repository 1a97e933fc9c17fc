"""Run directories: ``config.json``, ``metrics.csv``, checkpoints and final parameters.

A run directory written by ``lyajax train`` holds:

- ``config.json``   algorithm, env, seeds, every config field, versions (written first);
- ``metrics.csv``   one row per seed x evaluation: ``seed``, ``env_steps``, then metric names;
- ``checkpoint.npz`` the whole vmapped trainer carry after the last saved chunk;
- ``params.npz``    final agent parameters, one array per pytree path (both written and read
  by :mod:`lyajax.checkpoints`);
- ``curves.png``    learning curves (see :mod:`lyajax.plotting`);
- ``timing.json``   one record per training invocation (compile and run seconds, device,
  date), so that a run resumed over several calls still knows its total wall time.

Every file is written atomically (a temporary file in the same directory, then
``os.replace``), so a crash at any moment leaves either the previous or the new version,
never a torn file. An existing non-empty directory is never overwritten unless the caller
asks for it (``--force``) or continues it (``--resume``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

CONFIG = "config.json"
METRICS = "metrics.csv"
CHECKPOINT = "checkpoint.npz"
PARAMS = "params.npz"
CURVES = "curves.png"
TIMING = "timing.json"
RUN_FILES = (CONFIG, METRICS, CHECKPOINT, PARAMS, CURVES, TIMING)
MAX_SEED = 2**32 - 1
MAX_NUM_SEEDS = 100_000
#: Keys ``config.json`` must hold for ``--resume``.
CONFIG_KEYS = ("algo", "env", "sets", "steps", "seeds", "chunk_evals", "config", "fingerprint")


class RunDirError(ValueError):
    """A run directory is missing, would be overwritten, or holds unreadable files."""


# ----------------------------------------------------------------------------- seeds


def parse_seeds(spec: str) -> list[int]:
    """Parse a seed spec: ``"0-9"`` (inclusive range), ``"0,3,5"``, or a mix ``"0-2,7"``.

    Raises:
        ValueError: malformed spec, negative or duplicate seeds (message names the spec).
    """
    seeds: list[int] = []
    for part in str(spec).split(","):
        part = part.strip()
        try:
            if "-" in part[1:]:
                lo, hi = (int(x) for x in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                seeds.extend(range(lo, hi + 1))
            else:
                seeds.append(int(part))
        except ValueError:
            raise ValueError(
                f"--seeds = {spec!r}: expected integers >= 0 like '0-9', '0,3,5' or '0-2,7'"
            ) from None
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds = {spec!r}: seeds must be distinct integers >= 0")
    if max(seeds) > MAX_SEED:
        raise ValueError(
            f"--seeds = {spec!r}: seed {max(seeds)} is outside the allowed range "
            f"[0, {MAX_SEED}] (jax.random.key takes a uint32)"
        )
    if len(seeds) > MAX_NUM_SEEDS:
        raise ValueError(f"--seeds = {spec!r}: {len(seeds)} seeds; at most {MAX_NUM_SEEDS}")
    return seeds


# ----------------------------------------------------------------------------- files


def atomic_write(path: str | Path, write: Callable[[io.BufferedWriter], None]) -> None:
    """Write ``path`` via ``write(fileobj)`` into a temp file, fsync, then ``os.replace``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_json(path: str | Path, obj: Any) -> None:
    """Atomically write ``obj`` as indented JSON."""
    text = json.dumps(obj, indent=2, sort_keys=False) + "\n"
    atomic_write(path, lambda f: f.write(text.encode()))


def record_timing(run_dir: str | Path, summary: dict) -> None:
    """Append one training invocation's timing to ``run_dir/timing.json``."""
    path = Path(run_dir) / TIMING
    entries = read_timing(run_dir)
    keys = ("compile_s", "run_s", "evals_done", "finished", "stopped_by")
    entry = {k: summary.get(k) for k in keys}
    entry |= {"date": _utc_now(), "device": versions()["device"]}
    write_json(path, [*entries, entry])


def read_timing(run_dir: str | Path) -> list[dict]:
    """The invocations recorded by :func:`record_timing` (``[]`` if none, or unreadable)."""
    path = Path(run_dir) / TIMING
    try:
        entries = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    return entries if isinstance(entries, list) else []


def finished(run_dir: str | Path) -> bool:
    """Whether the run trained to its end: its final ``params.npz`` is there, or its latest
    ``timing.json`` entry says so (a directory copied without its weight files, e.g.
    results fetched from another machine, is still a finished run)."""
    run_dir = Path(run_dir)
    if (run_dir / PARAMS).is_file():
        return True
    entries = read_timing(run_dir)
    return bool(entries) and isinstance(entries[-1], dict) and entries[-1].get("finished") is True


def _utc_now() -> str:
    import datetime

    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")


def resume_command(run_dir: str | Path) -> str:
    """The shell command that continues a stopped run (quoted in every stop message)."""
    return f"lyajax train --resume {run_dir}"


def check_out_dir(path: str | Path, *, force: bool = False) -> None:
    """Raise ``RunDirError`` unless ``path`` can become a new run directory.

    Refused: a file; a path below a file; a directory (or the nearest existing parent)
    that this process cannot write; a non-empty directory without ``force``.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise RunDirError(f"--out {path} exists and is not a directory")
    existing = next(p for p in (path, *path.absolute().parents) if p.exists())
    if not existing.is_dir():
        raise RunDirError(f"--out {path}: {existing} is a file, not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise RunDirError(f"--out {path}: directory {existing} is not writable")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise RunDirError(
            f"--out {path} exists and is not empty; continue it with "
            f"'{resume_command(path)}' or overwrite it with --force"
        )


def prepare_run_dir(path: str | Path, *, force: bool = False) -> Path:
    """Create ``path`` for a new run, refusing to overwrite an existing non-empty one.

    Args:
        path: the ``--out`` directory.
        force: remove the run files of a previous run there (only the files listed in
            ``RUN_FILES``; anything else in the directory is left alone).

    Raises:
        RunDirError: ``path`` is a file, or a non-empty directory and ``force`` is false.
    """
    path = Path(path)
    check_out_dir(path, force=force)
    if path.is_dir():
        for name in RUN_FILES:
            (path / name).unlink(missing_ok=True)
        remove_stale_temps(path, any_pid=True)
    created = [p for p in (path, *path.absolute().parents) if not p.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".write_test{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        for p in created:  # innermost first: leave nothing behind
            if p.is_dir() and not any(p.iterdir()):
                p.rmdir()
        raise RunDirError(f"--out {path}: cannot create a run directory there ({e})") from None
    return path


def remove_stale_temps(run_dir: str | Path, *, any_pid: bool = False) -> list[Path]:
    """Delete the temporary files (``.<run file>.tmp<PID>``) that a killed writer left.

    A temp file of a process that is still alive is kept unless ``any_pid`` (``--force``).
    Returns the files removed.
    """
    removed = []
    for name in RUN_FILES:
        for tmp in Path(run_dir).glob(f".{name}.tmp*"):
            pid = tmp.name.rsplit(".tmp", 1)[1]
            if any_pid or not pid.isdigit() or not _pid_alive(int(pid)):
                tmp.unlink(missing_ok=True)
                removed.append(tmp)
    return removed


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # our own leftovers (an earlier in-process run) are stale too
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_config(run_dir: str | Path) -> dict:
    """Load ``RUN_DIR/config.json`` (``RunDirError`` naming the file if missing or corrupt)."""
    file = Path(run_dir) / CONFIG
    if not file.is_file():
        raise RunDirError(f"{file} not found: {run_dir} is not a lyajax run directory")
    try:
        record = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise RunDirError(f"{file} is not valid JSON ({e})") from None
    if not isinstance(record, dict):
        raise RunDirError(f"{file}: expected a JSON object, got {type(record).__name__}")
    return record


def read_resume_config(run_dir: str | Path) -> dict:
    """:func:`read_config` plus a check that every key ``--resume`` needs is there.

    Raises:
        RunDirError: missing or corrupt file, or missing keys (all of them named).
    """
    record = read_config(run_dir)
    missing = [k for k in CONFIG_KEYS if k not in record]
    if missing:
        raise RunDirError(
            f"{Path(run_dir) / CONFIG} lacks {', '.join(map(repr, missing))}: it was edited "
            "or written by an older lyajax; the run cannot be resumed from it"
        )
    return record


def versions() -> dict[str, str]:
    """Versions and device recorded in ``config.json``."""
    import lyajax

    dev = jax.devices()[0]
    return {
        "lyajax": lyajax.__version__,
        "jax": jax.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}",
        "matmul_precision": str(jax.config.jax_default_matmul_precision),
    }


def numeric_versions() -> dict:
    """The versions and settings that change a run's numbers (part of its fingerprint)."""
    import jaxlib

    import lyajax

    dev = jax.devices()[0]
    return {
        "lyajax": lyajax.__version__,
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "numpy": np.__version__,
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}",
        "matmul_precision": str(jax.config.jax_default_matmul_precision),
        "x64": bool(jax.config.jax_enable_x64),
    }


# ----------------------------------------------------------------------------- metrics


def flatten_metrics(metrics: Any) -> dict[str, np.ndarray]:
    """Host copies of a (possibly nested) metrics dict, keys joined with ``/``."""
    out: dict[str, np.ndarray] = {}
    for path, leaf in jax.tree_util.tree_flatten_with_path(metrics)[0]:
        name = "/".join(str(getattr(p, "key", getattr(p, "name", p))) for p in path)
        out[name] = np.asarray(leaf)
    return out


class MetricsLog:
    """The rows of ``metrics.csv``, kept in memory and rewritten atomically after each chunk.

    Columns: ``seed``, ``env_steps``, for a swept run ``sweep`` (each member's grid-point
    index, :mod:`lyajax.sweep`), then the metric names (``eval/*`` first, then the rest,
    each group sorted). Rows are ordered by evaluation, then member (seed, or grid point
    then seed).
    """

    def __init__(self, path: str | Path, seeds: Sequence[int], sweep: Sequence[int] | None = None):
        self.path = Path(path)
        self.seeds = list(seeds)
        self.sweep = None if sweep is None else [int(p) for p in sweep]
        if self.sweep is not None and len(self.sweep) != len(self.seeds):
            raise ValueError(f"{len(self.sweep)} sweep indices for {len(self.seeds)} members")
        self.keys = 2 if self.sweep is None else 3  # leading integer columns
        self.names: list[str] | None = None
        self.rows: list[list] = []

    @property
    def num_evals(self) -> int:
        """Evaluations recorded so far (rows / seeds)."""
        return len(self.rows) // len(self.seeds)

    def append(self, metrics: dict[str, np.ndarray], env_steps: Sequence[int]) -> None:
        """Add one chunk: ``metrics[name]`` is ``[num_seeds, C]``, ``env_steps`` has ``C``."""
        if {"seed", "env_steps", "sweep"} & set(metrics):
            raise ValueError("metric names 'seed', 'env_steps', 'sweep' are reserved for the CSV")
        if self.names is None:
            evals = sorted(n for n in metrics if n.startswith("eval/"))
            self.names = evals + sorted(n for n in metrics if not n.startswith("eval/"))
        if set(metrics) != set(self.names):
            raise ValueError(f"metric names changed: {sorted(metrics)} vs {self.names}")
        for name, value in metrics.items():
            if value.shape != (len(self.seeds), len(env_steps)):
                raise ValueError(
                    f"metric {name!r} has shape {value.shape}; expected "
                    f"[num_seeds={len(self.seeds)}, chunk={len(env_steps)}] (scalars per eval)"
                )
        for j, steps in enumerate(env_steps):
            for i, seed in enumerate(self.seeds):
                values = [_f9(metrics[n][i, j]) for n in self.names]
                lead = [seed, int(steps)] + ([] if self.sweep is None else [self.sweep[i]])
                self.rows.append(lead + values)

    def flush(self) -> None:
        """Atomically rewrite the CSV with all rows."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        lead = ["seed", "env_steps"] + ([] if self.sweep is None else ["sweep"])
        w.writerow(lead + list(self.names or []))
        k = self.keys
        for row in self.rows:
            w.writerow(row[:k] + [format(v, ".9g") for v in row[k:]])
        atomic_write(self.path, lambda f: f.write(buf.getvalue().encode()))

    def load(self, num_evals: int) -> None:
        """Read the CSV back, keeping only the first ``num_evals`` evaluations (resume)."""
        table = read_metrics(self.path)
        lead = ["seed", "env_steps"] + ([] if self.sweep is None else ["sweep"])
        if self.sweep is not None and "sweep" not in table:
            raise RunDirError(f"{self.path} has no 'sweep' column, but the run is a sweep")
        self.names = [n for n in table if n not in lead]
        n = num_evals * len(self.seeds)
        if len(table["seed"]) < n:
            raise RunDirError(
                f"{self.path} holds {len(table['seed'])} rows; the checkpoint needs {n}"
            )
        cols = [table[k].astype(int) for k in lead] + [table[k] for k in self.names]
        k0 = self.keys
        self.rows = [
            [int(c[r]) if k < k0 else float(c[r]) for k, c in enumerate(cols)] for r in range(n)
        ]


def _f9(x: Any) -> float:
    """A float rounded to 9 significant digits: exact for float32, as written to the CSV."""
    return float(format(float(x), ".9g"))


def read_metrics(path: str | Path) -> dict[str, np.ndarray]:
    """Read a ``metrics.csv`` into ``{column: [rows] float64 array}``.

    Raises:
        RunDirError: missing file, no ``seed``/``env_steps`` columns, or a malformed row
            (the message names the file and the line).
    """
    path = Path(path)
    if not path.is_file():
        raise RunDirError(f"{path} not found")
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if not header or header[:2] != ["seed", "env_steps"]:
            raise RunDirError(f"{path}: expected a header starting with 'seed,env_steps'")
        data = []
        for lineno, row in enumerate(reader, start=2):
            try:
                if len(row) != len(header):
                    raise ValueError
                data.append([float(v) for v in row])
            except ValueError:
                raise RunDirError(f"{path}, line {lineno}: malformed row {row!r}") from None
    arr = np.asarray(data, dtype=np.float64).reshape(len(data), len(header))
    return {name: arr[:, k] for k, name in enumerate(header)}


def first_nan(metrics: dict[str, np.ndarray], seeds: Sequence[int], env_steps: Sequence[int]):
    """``(metric, seed, env_steps)`` of the first non-finite value in a chunk, else None."""
    for j, steps in enumerate(env_steps):
        for i, seed in enumerate(seeds):
            for name in sorted(metrics):
                v = metrics[name][i, j]
                if isinstance(v, float | np.floating) and not math.isfinite(float(v)):
                    return name, seed, int(steps)
    return None
