"""Shared helpers of the benchmark scripts: device/version record, timing, JSON, Markdown.

Every benchmark records where it ran (:func:`environment_record`: backend, device kind,
versions of jax/jaxlib/mujoco/mujoco-mjx/numpy, ``JAX_DEFAULT_MATMUL_PRECISION``), times the
XLA compile separately from steady-state calls (:func:`time_compiled`, with
``block_until_ready``), writes one JSON file (:func:`write_json`) and renders Markdown tables
(:func:`markdown_table`). Timings are never asserted by tests (DESIGN.md §7).

GPU runs: set ``JAX_DEFAULT_MATMUL_PRECISION=highest`` for float32-exact matmuls (the default
uses TF32 on Ampere and later); the value in effect is recorded either way.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import re
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import jax

from benchmarks import gpu_lock

_PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "numpy", "optax", "gymnasium", "brax")
_PACKAGES += ("stable-baselines3", "torch")  # the peers, where installed


def package_version(name: str) -> str | None:
    """Installed version of a distribution, or ``None`` if it is not installed."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def environment_record() -> dict[str, Any]:
    """Where and with what a benchmark ran (device, versions, precision, time)."""
    devices = jax.devices()
    return {
        "backend": jax.default_backend(),
        "device_kind": devices[0].device_kind,
        "num_devices": len(devices),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "versions": {name: package_version(name) for name in _PACKAGES},
        "JAX_DEFAULT_MATMUL_PRECISION": os.environ.get("JAX_DEFAULT_MATMUL_PRECISION"),
        "jax_default_matmul_precision": str(jax.config.jax_default_matmul_precision),
        "x64": bool(jax.config.jax_enable_x64),
        "XLA_FLAGS": os.environ.get("XLA_FLAGS"),
        "utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def device_tag() -> str:
    """Short file-name tag of the first device, e.g. ``cpu`` or ``nvidia_h100_80gb_hbm3``."""
    if jax.default_backend() == "cpu":
        return "cpu"
    kind = jax.devices()[0].device_kind.lower()
    return re.sub(r"[^a-z0-9]+", "_", kind).strip("_") or jax.default_backend()


def block(tree: Any) -> Any:
    """``block_until_ready`` on every array leaf (works on any pytree)."""
    return jax.tree.map(
        lambda x: x.block_until_ready() if hasattr(x, "block_until_ready") else x, tree
    )


def time_compiled(
    fn: Callable, args: Sequence[Any], *, repeats: int = 5, feed: Callable | None = None
) -> dict[str, Any]:
    """Compile ``jax.jit(fn)`` for ``args`` and time it.

    Args:
        fn: function to jit.
        args: example arguments (also the first call's inputs).
        repeats: number of timed steady-state calls (after one warm-up call).
        feed: optional ``feed(args, out) -> args`` giving the next call's inputs from the
            previous output (e.g. carry env states forward so every call does fresh work).

    With :data:`benchmarks.gpu_lock.PATH` set, the compile holds the lock shared and the
    calls hold it alone (``compile_s`` then includes waits for other processes' runs).

    Returns:
        ``compile_s`` (lower + compile), ``first_call_s`` (warm-up), ``call_s`` (all timed
        calls), ``call_s_median`` and ``call_s_min``, and the last output under ``out``.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    t0 = time.perf_counter()
    with gpu_lock.turn(shared=True):
        compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    with gpu_lock.turn():
        t0 = time.perf_counter()
        out = block(compiled(*args))
        first_call_s = time.perf_counter() - t0
        calls = []
        for _ in range(repeats):
            if feed is not None:
                args = feed(args, out)
            t0 = time.perf_counter()
            out = block(compiled(*args))
            calls.append(time.perf_counter() - t0)
    return {
        "compile_s": compile_s,
        "first_call_s": first_call_s,
        "call_s": calls,
        "call_s_median": statistics.median(calls),
        "call_s_min": min(calls),
        "out": out,
    }


def solver_record(env: Any) -> dict | None:
    """The MuJoCo options the env's model runs with (``None`` for non-MuJoCo envs)."""
    sim = getattr(getattr(env, "unwrapped", env), "sim", None)
    if sim is None or not hasattr(sim, "mj_model"):
        return None
    opt = sim.mj_model.opt
    return {
        "solver": int(opt.solver),
        "iterations": int(opt.iterations),
        "ls_iterations": int(opt.ls_iterations),
        "tolerance": float(opt.tolerance),
        "timestep": float(opt.timestep),
        "integrator": int(opt.integrator),
        "cone": int(opt.cone),
        "frame_skip": int(sim.frame_skip),
        "qvel_bound": sorted({float(b) for b in sim.qvel_bound}),
    }


def write_json(path: str | os.PathLike, record: dict[str, Any]) -> Path:
    """Write ``record`` as indented JSON, creating parent folders; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2, sort_keys=False, default=str) + "\n")
    return path


def load_rows(path: str | os.PathLike) -> list[dict]:
    """The ``rows`` of an earlier result file at ``path`` (none if there is no file): for a
    script run with ``--append`` by several harness steps writing one file."""
    path = Path(path)
    return json.loads(path.read_text())["rows"] if path.exists() else []


def finish(out: str | os.PathLike, record: dict[str, Any], markdown: str) -> dict[str, Any]:
    """The end of a benchmark's ``main``: ``markdown`` (its table) stored in ``record``
    under ``"markdown"``, the JSON written to ``out``, the table printed and the path told
    on stderr. Returns ``record``."""
    record["markdown"] = markdown
    write_json(out, record)
    print(record["markdown"])
    print(f"wrote {out}", file=sys.stderr)
    return record


def format_number(x: Any) -> str:
    """Readable numbers for tables: 1.23 M, 45.6 k, 0.123."""
    if x is None:
        return "–"
    if isinstance(x, str):
        return x
    if isinstance(x, int) and not isinstance(x, bool):
        return str(x)  # counts (batch, seeds) stay exact
    x = float(x)
    for scale, unit in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if abs(x) >= scale:
            return f"{x / scale:.3g}{unit}"
    return f"{x:.3g}"


def markdown_table(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    """A GitHub Markdown table; numbers go through :func:`format_number`."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(format_number(c) for c in row) + " |")
    return "\n".join(lines)


def parse_int_list(text: str, field: str) -> list[int]:
    """``"1,1024,65536"`` -> ``[1, 1024, 65536]`` (positive ints), else ``ValueError``."""
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{field} must be comma-separated positive ints, got {text!r}") from None
    if not values or min(values) < 1:
        raise ValueError(f"{field} must be comma-separated positive ints, got {text!r}")
    return values
