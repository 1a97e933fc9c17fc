"""Compile cost of the on-policy trainer and of the persistent compilation cache (CPU or GPU).

Rows (``--modes``): ``lower`` and XLA ``compile`` seconds of ``jit(vmap(train))`` for PPO on
``--env`` with the trainer's ``reset_mode`` ``per_step`` or ``per_iteration``, and with the
``TraceOnce`` env wrapper the trainers apply switched off (``per_iteration-no-trace-once``:
``lyajax.train.trace_once.trace_once`` replaced by the identity for that row only), so the effect
of each piece shows separately. ``--cache`` adds two identical ``lyajax train`` processes
(small SAC on ``cartpole-cost``) sharing one ``--compile-cache`` directory: the compile time
each prints, cold and warm.

    python -m benchmarks.compile_time --env brax:ant --out benchmarks/results/compile_cpu.json
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import subprocess
import sys
import tempfile
import time

import jax

from benchmarks import common
from benchmarks.onpolicy import make_env
from lyajax import algos
from lyajax.train import on_policy, trace_once

MODES = ("per_step", "per_iteration", "per_iteration-no-trace-once")


def trainer_compile(env, params, mode: str, num_envs: int) -> dict:
    mod = algos.module("ppo")
    cfg = dataclasses.replace(mod.Config(), num_minibatches=4, num_epochs=2, hidden=(64, 64))
    agent = mod.make(env.obs_size, env.action_size, cfg)
    loop = on_policy.OnPolicyConfig(
        num_envs=num_envs, unroll_length=16, total_steps=num_envs * 32,
        eval_every=num_envs * 16, eval_episodes=16, eval_max_steps=20,
        reset_mode=mode.split("-")[0],
    )  # fmt: skip
    real = trace_once.trace_once
    if mode.endswith("no-trace-once"):
        trace_once.trace_once = lambda e: e
    try:
        trainer = on_policy.make_train(env, params, agent, loop)
        keys = jax.random.split(jax.random.key(0), 1)
        t0 = time.perf_counter()
        lowered = jax.jit(jax.vmap(trainer.train)).lower(keys)
        t1 = time.perf_counter()
        lowered.compile()
        t2 = time.perf_counter()
    finally:
        trace_once.trace_once = real
    return {"mode": mode, "num_envs": num_envs, "lower_s": t1 - t0, "compile_s": t2 - t1}


def cache_rows() -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for run in ("cold", "warm"):
            cmd = [sys.executable, "-m", "lyajax.cli", "train", "--algo", "sac"]
            cmd += ["--env", "cartpole-cost", "--steps", "1000", "--no-progress"]
            cmd += ["--compile-cache", f"{tmp}/xla", "--out", f"{tmp}/{run}"]
            for s in ("hidden=16,16", "eval_every=500", "warmup_steps=200", "eval_episodes=2",
                      "grad_steps_per_iter=4", "batch_size=32", "env.max_steps=50"):  # fmt: skip
                cmd += ["--set", s]
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            seconds = float(re.search(r"compile ([\d.]+) s", out)[1])
            rows.append({"cache": run, "compile_s": seconds})
    return rows


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--env", default="point-circle", help="registry name or brax:<name>")
    p.add_argument("--num-envs", type=int, default=128)
    p.add_argument("--modes", default=",".join(MODES))
    p.add_argument("--cache", action="store_true", help="also time the compile cache")
    args = p.parse_args(argv)
    env, params = make_env(args.env)
    record = {"environment": common.environment_record(), "args": vars(args), "rows": []}
    rows = record["rows"]
    for mode in args.modes.split(","):
        if mode not in MODES:
            raise SystemExit(f"--modes: unknown {mode!r}; allowed: {', '.join(MODES)}")
        rows.append({"env": args.env, **trainer_compile(env, params, mode, args.num_envs)})
        common.write_json(args.out, record)  # after every row: a killed job keeps them
        print(rows[-1], flush=True)
    if args.cache:
        rows += cache_rows()
        print(rows[-2:], flush=True)
    common.write_json(args.out, record)


if __name__ == "__main__":
    main()
