"""Off-policy throughput: lyajax LAC / SAC on ``cartpole-cost`` vs Stable-Baselines3 SAC.

Ours: ``jax.vmap(trainer.train)`` over 1, 4, 16, 64 seeds, one compiled program each;
compile (``lower().compile()``) is timed separately from the steady-state call. env steps/s
= seeds x budget / wall; gradient steps/s = seeds x gradient steps / wall (one evaluation
per ``eval_every`` included, as in a real run).

Peer: SB3 ``SAC`` on the same env through ``envs_jax.gymnasium.GymnasiumEnv`` with the same
settings: 256-256 ReLU nets, lr 3e-4, batch 256, tau 0.005, gamma 0.99, automatic entropy
with target -1, 1000 random warm-up steps, ``train_freq = k = 100`` env steps and
``gradient_steps = m`` (code: 50, notes §1.0) - i.e. the same gradient steps per env step.
SB3/torch are optional (``pip install torch==2.13.0 stable-baselines3``); without them the
peer is skipped with a message. SB3 reward = -cost on this MDP task.

    python -m benchmarks.offpolicy --out benchmarks/results/offpolicy_h100.json
    python -m benchmarks.offpolicy --tiny --out /tmp/offpolicy_cpu.json   # CPU smoke

Every row records the ``XLA_FLAGS`` its process ran under (``xla_flags``); with
``--append`` a run adds its rows to those already in ``--out``, which is how the
``offpolicy-xla`` suite times the same program under several XLA settings, one process each.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import jax

from benchmarks import common
from envs_jax.registry import make
from lyajax.agents import lac, sac
from lyajax.train.off_policy import OffPolicyConfig, make_train

ENV = "cartpole-cost"


def agent_config(algo: str, hidden: tuple[int, ...]):
    if algo == "lac":
        base = lac.default_config(ENV)
        return lac, dataclasses.replace(base, actor_hidden=hidden, lyapunov_hidden=hidden)
    return sac, dataclasses.replace(sac.default_config(ENV), hidden=hidden)


def bench_ours(algo: str, seeds: int, cfg: OffPolicyConfig, hidden, repeats: int = 1) -> dict:
    env, params = make(ENV)
    module, acfg = agent_config(algo, hidden)
    trainer = make_train(env, params, module.make(env.obs_size, env.action_size, acfg), cfg)
    keys = jax.random.split(jax.random.key(0), seeds)
    t = common.time_compiled(jax.vmap(trainer.train), (keys,), repeats=repeats)
    metrics = t.pop("out")[1]
    wall = t["call_s_median"]
    grad_steps = cfg.num_evals * cfg.iters_per_eval * cfg.grad_steps_per_iter
    return {
        "impl": "lyajax", "algo": algo, "seeds": seeds, "compile_s": t["compile_s"],
        "first_call_s": t["first_call_s"], "wall_s": wall, "repeats": repeats,
        "env_steps_per_s": seeds * cfg.budget / wall,
        "grad_steps_per_s": seeds * grad_steps / wall,
        "final_eval_cost_mean": float(metrics["eval/cost"][:, -1].mean()),
        "final_eval_length_mean": float(metrics["eval/length"][:, -1].mean()),
        "xla_flags": os.environ.get("XLA_FLAGS"),
    }  # fmt: skip


def bench_sb3(cfg: OffPolicyConfig, hidden) -> dict | None:
    try:
        import torch
        from stable_baselines3 import SAC
    except ImportError as e:
        print(f"[offpolicy] Stable-Baselines3 peer skipped: {e}")
        return None
    from envs_jax.gymnasium import GymnasiumEnv

    torch.set_num_threads(1)
    env, params = make(ENV)
    model = SAC(
        "MlpPolicy", GymnasiumEnv(env, params, seed=0), learning_rate=3e-4,
        buffer_size=cfg.capacity, learning_starts=cfg.warmup_steps, batch_size=cfg.batch_size,
        tau=0.005, gamma=0.99, train_freq=(cfg.steps_per_iter, "step"),
        gradient_steps=cfg.grad_steps_per_iter, ent_coef="auto", target_entropy=-1.0,
        policy_kwargs={"net_arch": list(hidden)}, device="cpu", seed=0, verbose=0,
    )  # fmt: skip
    t0 = time.perf_counter()
    model.learn(total_timesteps=cfg.budget)
    wall = time.perf_counter() - t0
    grad_steps = (cfg.budget - cfg.warmup_steps) // cfg.steps_per_iter * cfg.grad_steps_per_iter
    return {
        "impl": "sb3", "algo": "sac", "seeds": 1, "wall_s": wall,
        "env_steps_per_s": cfg.budget / wall, "grad_steps_per_s": grad_steps / wall,
        "torch_threads": 1, "sb3_version": common.package_version("stable-baselines3"),
    }  # fmt: skip


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--algos", default="lac,sac")
    p.add_argument("--seeds", default="1,4,16,64")
    p.add_argument("--steps", type=int, default=20_000, help="env steps per seed")
    p.add_argument("--grad-steps", type=int, default=50, help="m per k=100 env steps")
    p.add_argument("--sb3-steps", type=int, default=5_000)
    p.add_argument("--no-sb3", action="store_true")
    p.add_argument("--append", action="store_true", help="keep the rows already in --out")
    p.add_argument("--repeats", type=int, default=1, help="timed calls per row (median)")
    p.add_argument("--tiny", action="store_true", help="CPU smoke: 2k steps, 1,2 seeds, 32-32")
    a = p.parse_args(argv)
    hidden = (256, 256)
    seeds = common.parse_int_list(a.seeds, "--seeds")
    steps, sb3_steps = a.steps, a.sb3_steps
    if a.tiny:
        hidden, seeds, steps, sb3_steps = (32, 32), [1, 2], 2048, 2048
    mk = lambda n: OffPolicyConfig(
        total_steps=n, steps_per_iter=100, grad_steps_per_iter=a.grad_steps, eval_every=2000
    )
    cfg = mk(steps)
    record = {
        "benchmark": "offpolicy", "env": ENV, "environment": common.environment_record(),
        "config": {**dataclasses.asdict(cfg), "hidden": hidden, "sb3_steps": sb3_steps},
        "rows": [],
    }  # fmt: skip
    rows = record["rows"] = common.load_rows(a.out) if a.append else []
    for algo in a.algos.split(","):
        for s in seeds:
            rows.append(bench_ours(algo, s, cfg, hidden, a.repeats))
            common.write_json(a.out, record)  # after every row: a killed job keeps them
            print(rows[-1])
    peer = None if a.no_sb3 else bench_sb3(mk(sb3_steps), hidden)
    if peer:
        rows.append(peer)
        print(peer)
    if peer:  # rows appended without a peer keep what their own run computed
        for r in rows:
            r["vs_sb3_env_steps"] = r["env_steps_per_s"] / peer["env_steps_per_s"]
    common.write_json(a.out, record)
    header = ["impl", "algo", "seeds", "compile s", "env steps/s", "grad steps/s", "x SB3"]
    keys = ["impl", "algo", "seeds", "compile_s", "env_steps_per_s", "grad_steps_per_s"]
    table = [[r.get(k) for k in keys] + [r.get("vs_sb3_env_steps")] for r in rows]
    print(common.markdown_table(table, header))


if __name__ == "__main__":
    main()
