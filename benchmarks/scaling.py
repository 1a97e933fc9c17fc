"""Multi-device scaling: seeds/s and env-steps/s from 1 to all devices.

Three layouts, each timed at 1, 2, 4, ... and all devices (``--devices``):

- ``seeds``: LAC on ``cartpole-cost`` and PPO / LPPO on an MJX task, ``--seeds-per-device``
  seeds per device (weak scaling: ``S = seeds_per_device * D``), the vmapped seed axis
  split over a 1-D mesh by :func:`lyajax.parallel.shard_seeds`; seeds share nothing.
  Linear scaling = seeds/s growing as D (goal: >= 0.85 x linear at 8 GPUs).
- ``envs``: ONE PPO / LPPO learner whose ``num_envs = envs_per_device * D`` envs are split
  over the mesh by :func:`lyajax.parallel.shard_envs`; the SGD update runs replicated on the
  all-gathered rollout (``docs/parallel.md``), so this measures what env-axis sharding of
  one learner gives, not a linear-scaling promise.

For each point: compile time (``lower().compile()``, separate), then the steady-state wall
time of ``--repeats`` full trainings (``block_until_ready``); seeds/s = S / wall (whole
training runs per second), env-steps/s = S x env steps per run / wall, efficiency =
throughput(D) / (D x throughput(1)). The MJX task defaults to ``ant-safe-fast`` (the cheap
solver, ``envs_jax.mjx.base.SOLVERS``); where the MJX envs are not registered it falls back
to ``cartpole-cost`` and records that. Record: device kind and count, versions, precision.

    python -m benchmarks.scaling --out benchmarks/results/scaling_h100x8.json
    XLA_FLAGS=--xla_force_host_platform_device_count=4 \\
        python -m benchmarks.scaling --tiny --out /tmp/scaling_cpu4.json      # CPU smoke
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import jax

import envs_jax
from benchmarks import common
from lyajax import algos, parallel
from lyajax.train import off_policy, on_policy

# (steps per run, LAC widths, PPO num_envs per device, unroll, epochs, minibatches)
PRESETS = {
    "gpu": dict(lac_steps=20_000, lac_hidden=(256, 256), ppo_steps=262_144, unroll=128,
                epochs=4, minibatches=4, eval_episodes=4),
    "tiny": dict(lac_steps=200, lac_hidden=(16, 16), ppo_steps=256, unroll=8,
                 epochs=1, minibatches=2, eval_episodes=1),
}  # fmt: skip


def device_counts(text: str) -> list[int]:
    """``"all"`` -> 1, 2, 4, ... up to and including ``jax.device_count()``."""
    n = jax.device_count()
    if text != "all":
        counts = common.parse_int_list(text, "--devices")
        for c in counts:
            parallel.make_mesh(c)  # ValueError when more than exist
        return counts
    counts = [c for c in (1, 2, 4, 8, 16, 32, 64) if c < n]
    return counts + [n]


def lac_trainer(p: dict, env_name: str = "cartpole-cost"):
    env, params = envs_jax.make(env_name)
    mod = algos.module("lac")
    cfg = dataclasses.replace(
        mod.default_config(env_name), actor_hidden=p["lac_hidden"], lyapunov_hidden=p["lac_hidden"]
    )
    agent = mod.make(env.obs_size, env.action_size, cfg)
    loop = off_policy.OffPolicyConfig(
        total_steps=p["lac_steps"], eval_every=p["lac_steps"], eval_episodes=p["eval_episodes"],
        warmup_steps=min(1000, p["lac_steps"] // 2), batch_size=min(256, p["lac_steps"] // 2),
        steps_per_iter=min(100, p["lac_steps"] // 4), grad_steps_per_iter=50,
    )  # fmt: skip
    return off_policy.make_train(env, params, agent, loop), loop.budget


def ppo_trainer(algo: str, env_name: str, num_envs: int, p: dict):
    env, params = envs_jax.make(env_name)
    mod = algos.module(algo)
    cfg = dataclasses.replace(
        mod.default_config(env_name), num_epochs=p["epochs"], num_minibatches=p["minibatches"]
    )
    agent = mod.make(env.obs_size, env.action_size, cfg)
    steps = max(p["ppo_steps"], num_envs * p["unroll"])
    loop = on_policy.OnPolicyConfig(
        num_envs=num_envs, unroll_length=p["unroll"], total_steps=steps, eval_every=steps,
        eval_episodes=p["eval_episodes"],
    )  # fmt: skip
    steps_per_run = loop.num_iterations * loop.steps_per_iteration
    return on_policy.make_train(env, params, agent, loop), steps_per_run


def time_calls(fn, args, repeats: int) -> dict:
    """Steady-state wall seconds of ``fn(*args)`` (already compiled), ``repeats`` times."""
    common.block(fn(*args))  # first call after compile: transfers, allocation
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        common.block(fn(*args))
        walls.append(time.perf_counter() - t0)
    return {"wall_s": walls, "wall_s_median": statistics.median(walls)}


def bench_seeds(trainer, steps: int, d: int, seeds_per_device: int, repeats: int) -> dict:
    mesh = parallel.make_mesh(d)
    seeds = seeds_per_device * d
    keys = jax.random.split(jax.random.key(0), seeds)
    train = parallel.shard_seeds(trainer.train, mesh, pad=False)
    compile_s = train.compile(keys)
    rec = time_calls(train, (keys,), repeats)
    wall = rec["wall_s_median"]
    return dict(rec, devices=d, seeds=seeds, compile_s=compile_s, env_steps_per_run=steps,
                seeds_per_s=seeds / wall, env_steps_per_s=seeds * steps / wall)  # fmt: skip


def bench_envs(algo: str, env_name: str, d: int, p: dict, envs_per_device: int, repeats: int):
    mesh = parallel.make_mesh(d)
    trainer, steps = ppo_trainer(algo, env_name, envs_per_device * d, p)
    key = jax.random.key(0)
    train = parallel.shard_envs(trainer.train, mesh)
    t0 = time.perf_counter()
    train.compile(key)
    compile_s = time.perf_counter() - t0
    rec = time_calls(train, (key,), repeats)
    return dict(rec, devices=d, num_envs=envs_per_device * d, compile_s=compile_s,
                env_steps_per_run=steps, env_steps_per_s=steps / rec["wall_s_median"])  # fmt: skip


def add_efficiency(rows: list[dict], key: str) -> None:
    base = next((r for r in rows if r["devices"] == 1), None)
    for r in rows:
        if base is not None:
            r["efficiency"] = r[key] / (r["devices"] * base[key])


def pick_mjx(requested: str) -> str:
    return requested if requested in envs_jax.names() else "cartpole-cost"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="JSON output path")
    ap.add_argument("--devices", default="all", help="comma-separated counts or 'all'")
    ap.add_argument("--tiny", action="store_true", help="tiny sizes (CPU smoke test)")
    ap.add_argument("--seeds-per-device", type=int, default=8)
    ap.add_argument("--envs-per-device", type=int, default=512)
    ap.add_argument("--ppo-env", default="ant-safe-fast")
    ap.add_argument("--algos", default="lac,ppo,lppo", help="subset of lac,ppo,lppo")
    ap.add_argument("--layouts", default="seeds,envs", help="subset of seeds,envs")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    p = PRESETS["tiny" if args.tiny else "gpu"]
    counts = device_counts(args.devices)
    mjx = pick_mjx(args.ppo_env)
    algos_ = [a.strip() for a in args.algos.split(",") if a.strip()]
    layouts = [x.strip() for x in args.layouts.split(",") if x.strip()]
    record = {"environment": common.environment_record(), "preset": p, "args": vars(args),
              "ppo_env": mjx, "results": {}}  # fmt: skip
    for algo in algos_:
        if "seeds" in layouts:
            if algo == "lac":
                trainer, steps, env_name = *lac_trainer(p), "cartpole-cost"
            else:
                trainer, steps = ppo_trainer(algo, mjx, args.envs_per_device // 8 or 1, p)
                env_name = mjx
            rows = [bench_seeds(trainer, steps, d, args.seeds_per_device, args.repeats)
                    for d in counts]  # fmt: skip
            add_efficiency(rows, "seeds_per_s")
            record["results"][f"{algo}/seeds/{env_name}"] = rows
            common.write_json(args.out, record)  # after every case: a killed job keeps them
        if "envs" in layouts and algo != "lac":
            rows = [bench_envs(algo, mjx, d, p, args.envs_per_device, args.repeats)
                    for d in counts]  # fmt: skip
            add_efficiency(rows, "env_steps_per_s")
            record["results"][f"{algo}/envs/{mjx}"] = rows
            common.write_json(args.out, record)
    common.write_json(args.out, record)
    print(render(record))
    return record


def render(record: dict) -> str:
    """Markdown table of a scaling record."""
    env = record["environment"]
    rows = []
    for name, points in record["results"].items():
        for r in points:
            rows.append([name, r["devices"], r.get("seeds", 1), r.get("num_envs", "–"),
                         r["compile_s"], r["wall_s_median"], r.get("seeds_per_s", "–"),
                         r["env_steps_per_s"], r.get("efficiency", "–")])  # fmt: skip
    head = ["case", "devices", "seeds", "envs", "compile s", "wall s", "seeds/s",
            "env steps/s", "efficiency"]  # fmt: skip
    title = f"{env['device_kind']} x{env['num_devices']} ({env['backend']})"
    return f"{title}\n\n" + common.markdown_table(rows, head)


if __name__ == "__main__":
    main()
