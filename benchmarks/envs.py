"""Environment throughput: env steps/s of each env at several numbers of parallel envs.

One compiled program per (env, batch): a ``lax.scan`` of ``--steps`` steps of
``vmap(env_step)`` with uniform random actions in [-1, 1] and the trainers' auto-reset
(``lyajax.rollout.env_step``: step, then reset finished episodes in the same step), so the
number is what a training rollout pays for the env. The XLA compile is timed separately
(``compile_s``); steady state is the median of ``--repeats`` calls, each continuing from the
previous call's env states, timed with ``block_until_ready``.

    python -m benchmarks.envs --envs all --batch 1,1024,65536 \
        --out benchmarks/results/envs_<device>.json

Writes JSON (device, versions, precision, config, one row per env x batch) and prints a
Markdown table of env steps/s (rows: envs, columns: batch sizes).

``all`` leaves out the MJX tasks (any of them can still be named in ``--envs``): their
benchmark is :mod:`benchmarks.mjx_envs`, which times each one beside the raw ``mjx.step``
rate of the same model and brax's MJX envs.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import jax
import jax.numpy as jnp

import envs_jax
from benchmarks.common import (
    device_tag,
    environment_record,
    finish,
    markdown_table,
    parse_int_list,
    time_compiled,
    write_json,
)
from envs_jax.base import Discrete
from lyajax.rollout import env_step

MJX_PREFIXES = ("halfcheetah", "half-cheetah", "ant", "fetch")


def classic_names() -> list[str]:
    """Registered state-vector envs that are not MJX (the ``all`` of this benchmark); the
    pixel envs (``pong*``: 28 224 floats per observation) have ``benchmarks/pong_env.py``."""
    return [n for n in envs_jax.names() if not n.startswith((*MJX_PREFIXES, "pong"))]


def make_program(env: Any, params: Any, batch: int, steps: int):
    """``run(key, states) -> (key, states, reward_sum)``: ``steps`` vmapped auto-reset steps."""

    def sample(key):
        if isinstance(env.action_space, Discrete):
            return jax.random.randint(key, (), 0, env.action_space.n)
        return jax.random.uniform(key, (env.action_size,), jnp.float32, -1.0, 1.0)

    def one_env(key, state):
        k_act, k_step = jax.random.split(key)
        state, tr, _ = env_step(env, params, k_step, state, sample(k_act))
        return state, tr.reward

    def body(states, key):
        states, reward = jax.vmap(one_env)(jax.random.split(key, batch), states)
        return states, reward.sum()

    def run(key, states):
        key, k_run = jax.random.split(key)
        states, rewards = jax.lax.scan(body, states, jax.random.split(k_run, steps))
        return key, states, rewards.sum()

    return run


def time_env(name: str, batch: int, steps: int, repeats: int) -> dict[str, Any]:
    """:func:`benchmarks.common.time_compiled` of :func:`make_program` for ``batch`` envs
    ``name`` from fresh resets, each call continuing from the previous call's states."""
    env, params = envs_jax.make(name)
    key = jax.random.key(0)
    states = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(jax.random.split(key, batch), params)
    run = make_program(env, params, batch, steps)
    return time_compiled(
        run, (key, states), repeats=repeats, feed=lambda args, out: (out[0], out[1])
    )


def add_program_args(parser: argparse.ArgumentParser, batch: str) -> None:
    """The options of :func:`time_env`: ``--batch`` (default ``batch``), ``--steps``,
    ``--repeats``."""
    parser.add_argument("--batch", default=batch, help="comma list of parallel envs")
    parser.add_argument("--steps", type=int, default=100, help="scan length per call")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per cell")


def bench_env(name: str, batch: int, steps: int, repeats: int) -> dict[str, Any]:
    """Time one (env, batch) cell; returns its JSON row."""
    timing = time_env(name, batch, steps, repeats)
    median = timing["call_s_median"]
    return {
        "env": name,
        "batch": batch,
        "steps_per_call": steps,
        "compile_s": timing["compile_s"],
        "first_call_s": timing["first_call_s"],
        "call_s": timing["call_s"],
        "call_s_median": median,
        "env_steps_per_s": batch * steps / median,
        "env_steps_per_s_best": batch * steps / timing["call_s_min"],
    }


def render(rows: list[dict[str, Any]]) -> str:
    """Markdown: env steps/s per env (rows) and batch (columns), plus compile seconds."""
    batches = sorted({r["batch"] for r in rows})
    names = list(dict.fromkeys(r["env"] for r in rows))
    cell = {(r["env"], r["batch"]): r for r in rows}
    header = ["env"] + [f"{b} envs (steps/s)" for b in batches] + ["compile s (largest)"]
    table = []
    for n in names:
        got = [cell.get((n, b)) for b in batches]
        largest = [c for c in got if c is not None][-1]
        table.append([n] + [c and c["env_steps_per_s"] for c in got] + [largest["compile_s"]])
    return markdown_table(table, header)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", default="all", help="'all' (non-MJX envs) or comma list")
    add_program_args(parser, "1,1024,65536")
    parser.add_argument("--out", default=None, help="JSON path (default results/envs_<dev>)")
    args = parser.parse_args(argv)
    names = classic_names() if args.envs == "all" else args.envs.split(",")
    unknown = [n for n in names if n not in envs_jax.names()]
    if unknown:
        parser.error(f"--envs: unknown {unknown}; known: {', '.join(envs_jax.names())}")
    if args.steps < 1 or args.repeats < 1:
        parser.error(f"--steps and --repeats must be >= 1, got {args.steps}, {args.repeats}")
    batches = parse_int_list(args.batch, "--batch")
    out = args.out or f"benchmarks/results/envs_{device_tag()}.json"
    record = {
        "benchmark": "envs",
        "environment": environment_record(),
        "config": {"envs": names, "batch": batches, "steps": args.steps, "repeats": args.repeats},
        "results": [],
    }
    rows = record["results"]
    for name in names:
        for batch in batches:
            row = bench_env(name, batch, args.steps, args.repeats)
            rows.append(row)
            write_json(out, record)  # after every cell: a killed job keeps what it measured
            print(
                f"{name:24s} batch {batch:6d}: {row['env_steps_per_s']:12.4g} steps/s "
                f"(compile {row['compile_s']:.2f} s)",
                file=sys.stderr,
                flush=True,
            )
    return finish(out, record, render(rows))


if __name__ == "__main__":
    main()
