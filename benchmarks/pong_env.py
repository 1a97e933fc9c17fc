"""Pong-Safe throughput: env steps/s of the pure-JAX ``pong-safe`` next to the real game.

Ours: one compiled program per batch, a ``lax.scan`` of ``--steps`` steps of
``vmap(env_step)`` (the trainers' auto-reset, :func:`benchmarks.envs.make_program`) with
uniform random actions; every step is 4 emulator frames, the 84x84 grey preprocessing and the
4-frame stack rendered in JAX. Compile time is reported apart (``compile_s``); steady state is
the median of ``--repeats`` calls, each continuing from the previous call's states.

Peer: ``ale_py``'s ``AtariVectorEnv`` (the emulator with the same preprocessing in C++:
frameskip 4, max-pool of the last two frames, grey 84x84, stack 4; no sticky actions, no
no-op starts) on all CPU cores of the same machine, random actions, timed over ``--ale-steps``
vector steps after a warm-up. Skipped (recorded as such) when ale_py is not installed.

    python -m benchmarks.pong_env --batch 1,1024,8192 \
        --out benchmarks/results/pong_env_<device>.json

Writes JSON (device, versions incl. ale_py, config, one row per implementation x batch) and
prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import jax
import numpy as np

from benchmarks.common import (
    device_tag,
    environment_record,
    finish,
    markdown_table,
    package_version,
    parse_int_list,
    write_json,
)
from benchmarks.envs import add_program_args, time_env


def bench_jax(name: str, batch: int, steps: int, repeats: int) -> dict[str, Any]:
    """One (env, batch) cell of the JAX env; its JSON row."""
    timing = time_env(name, batch, steps, repeats)
    median = timing["call_s_median"]
    return {
        "impl": f"jax:{name}",
        "device": jax.devices()[0].device_kind,
        "batch": batch,
        "steps_per_call": steps,
        "compile_s": timing["compile_s"],
        "call_s": timing["call_s"],
        "call_s_median": median,
        "env_steps_per_s": batch * steps / median,
        "frames_per_s": 4 * batch * steps / median,
    }


def bench_ale(batch: int, steps: int, threads: int) -> dict[str, Any]:
    """ale_py's threaded vector env on the CPU; its JSON row."""
    from ale_py.vector_env import AtariVectorEnv

    env = AtariVectorEnv(
        "pong", batch, num_threads=threads, noop_max=0, repeat_action_probability=0.0,
        use_fire_reset=False, reward_clipping=False,
    )  # fmt: skip
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for _ in range(10):  # warm-up
        env.step(rng.integers(0, 6, batch))
    actions = rng.integers(0, 6, (steps, batch))
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    wall = time.perf_counter() - t0
    env.close()
    return {
        "impl": "ale_py.AtariVectorEnv",
        "device": f"cpu x {threads} threads",
        "batch": batch,
        "steps_per_call": steps,
        "compile_s": None,
        "call_s": [wall],
        "call_s_median": wall,
        "env_steps_per_s": batch * steps / wall,
        "frames_per_s": 4 * batch * steps / wall,
    }


def render(rows: list[dict[str, Any]]) -> str:
    """Markdown: one row per implementation x batch."""
    keys = ("impl", "device", "batch", "env_steps_per_s", "frames_per_s", "compile_s")
    table = [[r[k] for k in keys] for r in rows]
    header = ["implementation", "device", "envs", "env steps/s", "frames/s", "compile s"]
    return markdown_table(table, header)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="pong-safe", help="pong or pong-safe")
    add_program_args(parser, "1,1024,8192")
    parser.add_argument("--ale-batch", default="1,64", help="ale_py vector env sizes ('' = none)")
    parser.add_argument("--ale-steps", type=int, default=500, help="timed ale_py vector steps")
    parser.add_argument("--out", default=None, help="JSON path (default results/pong_env_<dev>)")
    args = parser.parse_args(argv)
    if args.env not in ("pong", "pong-safe"):
        parser.error(f"--env must be pong or pong-safe, got {args.env!r}")
    if min(args.steps, args.repeats, args.ale_steps) < 1:
        parser.error("--steps, --repeats and --ale-steps must be >= 1")
    batches = parse_int_list(args.batch, "--batch")
    ale_batches = parse_int_list(args.ale_batch, "--ale-batch") if args.ale_batch else []
    threads = os.cpu_count() or 1
    out = args.out or f"benchmarks/results/pong_env_{device_tag()}.json"
    env_record = environment_record()
    env_record["versions"]["ale-py"] = package_version("ale-py")
    record = {
        "benchmark": "pong_env",
        "environment": env_record,
        "config": {
            "env": args.env, "batch": batches, "steps": args.steps, "repeats": args.repeats,
            "ale_batch": ale_batches, "ale_steps": args.ale_steps, "ale_threads": threads,
        },
        "results": [],
        "skipped": [],
    }  # fmt: skip
    rows = record["results"]
    for batch in batches:
        rows.append(bench_jax(args.env, batch, args.steps, args.repeats))
        write_json(out, record)  # after every cell: a killed job keeps what it measured
        print(f"jax batch {batch}: {rows[-1]['env_steps_per_s']:.4g} steps/s", file=sys.stderr)
    if ale_batches and package_version("ale-py") is None:
        record["skipped"].append("ale_py not installed: no CPU peer")
        ale_batches = []
    for batch in ale_batches:
        rows.append(bench_ale(batch, args.ale_steps, threads))
        write_json(out, record)
        print(f"ale batch {batch}: {rows[-1]['env_steps_per_s']:.4g} steps/s", file=sys.stderr)
    return finish(out, record, render(rows))


if __name__ == "__main__":
    main()
