"""On-policy throughput: lyajax PPO / LPPO vs brax's own PPO trainer at identical settings.

Settings shared by both (brax's PPO names in brackets): ``num_envs`` [num_envs],
``unroll`` [unroll_length], ``batch_size`` [batch_size], ``minibatches`` [num_minibatches],
``epochs`` [num_updates_per_batch]; defaults = brax's published MJX ant PPO config (4096 envs,
unroll 5, batch 2048, 32 minibatches, 4 epochs). One brax training step collects
``batch_size * minibatches * unroll`` transitions as ``batch_size * minibatches / num_envs``
consecutive unrolls of ``unroll`` steps; ours collects the same count as ONE unroll of
``unroll * batch_size * minibatches / num_envs`` steps per env (80 by default), then the same
``epochs x minibatches`` SGD steps on minibatches of the same size. Only the GAE segment
length differs (brax bootstraps every ``unroll`` steps); the work per update is identical.
64-64 tanh policy and value nets, observation normalisation, lr 3e-4, clip 0.2, gamma 0.99,
GAE 0.95, entropy 0. Like-for-like env: brax's own MJX env (default ``ant``) runs in brax's
trainer directly and in ours through the adapter ``envs_jax.from_brax`` (the brax env wrapped
for lyajax), so both step the same physics. Without brax (e.g. on CPU here) the peer is
skipped with a message and ours run on an ``envs_jax`` env (``--env point-circle``).

Compile time is measured separately (``jit(...).lower(...).compile()``); steady-state env
steps/s = seeds x total_steps / wall of the compiled call (one evaluation included);
``env_steps_per_s_excl_eval`` subtracts the wall of that evaluation, compiled and timed
alone (``--time-eval-seeds``), since brax's ``training/sps`` excludes its evaluations. Our
runs are timed for 1 and for 16 vmapped seeds; brax's trainer has no seed axis (1 seed);
brax's compile and its own ``training/sps`` come from its progress callbacks.

    python -m benchmarks.onpolicy --out benchmarks/results/onpolicy_h100.json
    python -m benchmarks.onpolicy --tiny --out /tmp/onpolicy_cpu.json   # CPU smoke
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import time

import jax
import jax.numpy as jnp

from benchmarks import common
from lyajax import algos, rollout
from lyajax.train.on_policy import OnPolicyConfig, make_train


def make_env(name: str):
    """``brax:<name>`` through the adapter, else an ``envs_jax`` registry name."""
    if name.startswith("brax:"):
        from envs_jax import from_brax

        return from_brax.make(name.split(":", 1)[1])
    import envs_jax

    return envs_jax.make(name)


def bench_ours(algo: str, env, env_params, args, seeds: int) -> dict:
    mod = algos.module(algo)
    cfg = dataclasses.replace(
        mod.Config(), num_minibatches=args.minibatches, num_epochs=args.epochs, hidden=(64, 64)
    )
    agent = mod.make(env.obs_size, env.action_size, cfg)
    loop = OnPolicyConfig(
        num_envs=args.num_envs,
        unroll_length=our_unroll(args),
        total_steps=args.steps,
        eval_every=args.steps,
        eval_episodes=args.eval_episodes,
        eval_max_steps=args.eval_max_steps,
    )
    trainer = make_train(env, env_params, agent, loop)
    keys = jax.random.split(jax.random.key(0), seeds)
    fn = jax.jit(jax.vmap(trainer.train))
    t0 = time.perf_counter()
    compiled = fn.lower(keys).compile()
    compile_s = time.perf_counter() - t0
    print(f"[onpolicy] {algo} x{seeds}: compiled in {compile_s:.1f} s", flush=True)
    t0 = time.perf_counter()
    carry, metrics = compiled(keys)
    common.block(metrics)
    wall = time.perf_counter() - t0
    steps = loop.num_iterations * loop.steps_per_iteration
    row = {
        "peer": "lyajax",
        "algo": algo,
        "seeds": seeds,
        "compile_s": compile_s,
        "wall_s": wall,
        "env_steps_per_seed": steps,
        "env_steps_per_s": seeds * steps / wall,
        "eval_return_last": float(jnp.mean(metrics["eval/return"][:, -1])),
        "config": _config(args),
    }
    if seeds in args.time_eval_seeds:
        row.update(time_eval(env, env_params, agent, loop, carry.agent_state, keys))
        train_wall = max(wall - row["eval_wall_s"], 1e-9)
        row["env_steps_per_s_excl_eval"] = seeds * steps / train_wall
    return row


def time_eval(env, env_params, agent, loop: OnPolicyConfig, agent_state, keys) -> dict:
    """Compile and time the run's evaluation alone (brax's ``training/sps`` excludes its evals).

    The same ``lyajax.rollout.evaluate`` call the trainer makes once per chunk (here with
    its own reset of ``eval_episodes`` states, which the trainer draws with its iteration
    resets for costly envs: a slight over-estimate of the evaluation's share).
    """
    steps = loop.eval_max_steps or int(env.max_steps)

    def evaluate(state, key):
        policy = lambda k, obs: agent.act(k, state, obs, deterministic=True)[0]
        return rollout.evaluate(env, env_params, policy, key, loop.eval_episodes, steps)

    fn = jax.jit(jax.vmap(evaluate))
    t0 = time.perf_counter()
    compiled = fn.lower(agent_state, keys).compile()
    compile_s = time.perf_counter() - t0
    common.block(compiled(agent_state, keys))  # warm
    t0 = time.perf_counter()
    common.block(compiled(agent_state, keys))
    return {"eval_compile_s": compile_s, "eval_wall_s": time.perf_counter() - t0}


def our_unroll(args) -> int:
    """Steps per env per iteration that collect brax's transitions per training step."""
    per_step = args.batch_size * args.minibatches * args.unroll
    if per_step % args.num_envs:
        raise ValueError(
            f"batch_size*minibatches*unroll = {per_step} is not a multiple of num_envs"
            f" = {args.num_envs}"
        )
    return per_step // args.num_envs


def bench_brax(name: str, args) -> dict:
    try:
        from benchmarks import brax_compat

        shim = brax_compat.install()
        from brax import envs as brax_envs
        from brax.training.agents.ppo import networks as ppo_networks
        from brax.training.agents.ppo import train as ppo_train
    except ImportError as err:
        print(f"[onpolicy] brax not installed ({err}); skipping the brax PPO peer")
        return {"peer": "brax", "skipped": str(err)}
    env = brax_envs.get_environment(name.split(":", 1)[-1], backend="mjx")
    net = functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=(64, 64),
        value_hidden_layer_sizes=(64, 64),
        activation=jnp.tanh,
    )
    times, logs = [time.perf_counter()], []

    def progress(step, metrics):
        times.append(time.perf_counter())
        logs.append({k: float(v) for k, v in metrics.items() if k.startswith("training/")})

    t0 = time.perf_counter()
    ppo_train.train(
        environment=env,
        num_timesteps=args.steps,
        episode_length=1000,
        action_repeat=1,
        num_envs=args.num_envs,
        unroll_length=args.unroll,
        batch_size=args.batch_size,
        num_minibatches=args.minibatches,
        num_updates_per_batch=args.epochs,
        learning_rate=3e-4,
        entropy_cost=0.0,
        discounting=0.99,
        gae_lambda=0.95,
        clipping_epsilon=0.2,
        normalize_observations=True,
        reward_scaling=1.0,
        num_evals=args.brax_evals,  # epochs = evals - 1; the first ones include compiles
        num_eval_envs=args.eval_episodes,
        seed=0,
        network_factory=net,
        progress_fn=progress,
    )
    wall = time.perf_counter() - t0
    epochs = [m for m in logs if "training/sps" in m]
    # training/walltime is cumulative over epochs; the first epoch(s) include the compile of
    # the training step, later ones do the same work compiled: first - fastest estimates it.
    walls = [m["training/walltime"] for m in epochs]
    epoch_s = [b - a for a, b in zip([0.0, *walls[:-1]], walls)]
    sps = [m["training/sps"] for m in epochs]
    return {
        "peer": "brax",
        "epoch_s": epoch_s,
        "train_step_compile_estimate_s": epoch_s[0] - min(epoch_s) if len(epoch_s) > 1 else None,
        "algo": "ppo",
        "seeds": 1,
        "shim_installed": shim,
        "wall_s": wall,
        "time_to_first_eval_s": times[1] - times[0] if len(times) > 1 else None,
        "env_steps_per_s": max(sps) if sps else None,  # the fastest (compiled) epoch
        "env_steps_per_s_wall": args.steps / wall,
        "config": _config(args),
    }


def _config(args) -> dict:
    keys = ("env", "num_envs", "unroll", "batch_size", "minibatches", "epochs", "steps")
    keys += ("eval_episodes", "eval_max_steps")
    return {**{k: getattr(args, k) for k in keys}, "lyajax_unroll_length": our_unroll(args)}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--env", default="brax:ant")
    p.add_argument("--algos", default="ppo,lppo")
    p.add_argument("--seeds", default="1,16")
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--unroll", type=int, default=5)
    p.add_argument("--batch-size", type=int, default=2048, help="brax's batch_size")
    p.add_argument("--minibatches", type=int, default=32)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--steps", type=int, default=2_000_000)
    p.add_argument("--eval-episodes", type=int, default=16)
    p.add_argument(
        "--eval-max-steps",
        type=int,
        default=100,
        help="horizon of our one evaluation, which the timed call includes (brax's sps "
        "excludes its evaluations); short so that it does not weigh on the rate",
    )
    p.add_argument(
        "--peer",
        choices=("auto", "only", "skip"),
        default="auto",
        help="brax PPO peer: after ours (auto), alone (only) or not at all (skip)",
    )
    p.add_argument(
        "--append",
        action="store_true",
        help="merge with the rows already in --out (ours and brax's peer run in separate "
        "processes on the GPU, so a killed one loses nothing else)",
    )
    p.add_argument(
        "--brax-evals",
        type=int,
        default=5,
        help="brax's num_evals: num_evals - 1 training epochs; brax's rate is the fastest "
        "epoch's training/sps (on CPU, with the compat shim, epochs 1 and 2 both compiled)",
    )
    p.add_argument(
        "--time-eval-seeds",
        default="1",
        help="seed counts whose rows also time the evaluation alone (one more compile each) "
        "and report env_steps_per_s_excl_eval; '' for none",
    )
    p.add_argument("--tiny", action="store_true", help="CPU smoke size on point-circle")
    args = p.parse_args(argv)
    te = args.time_eval_seeds
    args.time_eval_seeds = common.parse_int_list(te, "--time-eval-seeds") if te else []
    if args.tiny:
        args.env, args.num_envs, args.unroll, args.steps = "point-circle", 16, 32, 4096
        args.minibatches, args.seeds, args.eval_episodes = 4, "1,2", 4
        args.batch_size = 4  # one unroll of 32 steps per env per iteration
    rows = common.load_rows(args.out) if args.append else []
    if args.peer != "only":
        env, env_params = make_env(args.env)
        for seeds in common.parse_int_list(args.seeds, "--seeds"):  # every 1-seed row first
            for algo in args.algos.split(","):
                rows.append(bench_ours(algo, env, env_params, args, seeds))
                print(rows[-1], flush=True)
                _write(args, rows)
    if args.peer != "skip":
        if args.env.startswith("brax:"):
            rows.append(bench_brax(args.env, args))
        else:
            print("[onpolicy] --env is not a brax env: brax PPO peer skipped (needs the same env)")
            rows.append({"peer": "brax", "skipped": "env is not a brax env"})
        print(rows[-1], flush=True)
    _write(args, _with_ratios(rows))


def _with_ratios(rows: list[dict]) -> list[dict]:
    """Add ``ratio_vs_brax`` (1-seed rows, vs brax's steady-state sps) and ``wall_vs_1_seed``."""
    brax = [r for r in rows if r.get("peer") == "brax" and r.get("env_steps_per_s")]
    brax_sps = brax[-1]["env_steps_per_s"] if brax else None
    ours = [r for r in rows if r.get("peer") == "lyajax"]
    for r in ours:
        if r["seeds"] == 1 and brax_sps:
            r["ratio_vs_brax"] = r["env_steps_per_s"] / brax_sps
            if "env_steps_per_s_excl_eval" in r:
                r["ratio_vs_brax_excl_eval"] = r["env_steps_per_s_excl_eval"] / brax_sps
        one = [o for o in ours if o["algo"] == r["algo"] and o["seeds"] == 1]
        if one and r["seeds"] > 1:
            r["wall_vs_1_seed"] = r["wall_s"] / one[0]["wall_s"]
    return rows


def _write(args, rows: list[dict]) -> None:
    common.write_json(
        args.out, {"environment": common.environment_record(), "args": vars(args), "rows": rows}
    )


if __name__ == "__main__":
    main()
