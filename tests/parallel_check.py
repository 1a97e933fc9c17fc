"""Multi-device checks of ``lyajax.parallel`` on 4 virtual CPU devices (run in a subprocess).

``python tests/parallel_check.py OUT.json`` sets ``XLA_FLAGS`` before jax is imported, runs
tiny LAC and PPO trainings sharded and unsharded and an env-sharded PPO update, and writes
the measured differences as JSON; ``tests/test_parallel.py`` asserts on them. Written for
CPU (float32, ``JAX_DEFAULT_MATMUL_PRECISION`` irrelevant there).
"""

from __future__ import annotations

import collections
import json
import os
import re
import sys
import warnings
from pathlib import Path

# The repo root first: run as a script, sys.path[0] is tests/ (and the editable install's
# finder does not resolve envs_jax from every working directory).
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.cli_process import BACKEND_OPT  # noqa: E402  (no JAX import there)

NUM_DEVICES = 4
# LLVM at -O0 for XLA:CPU's generated code: every program here is compiled, run once on a
#: few hundred env steps and compared with its sharded or unsharded twin, so compile time is
#: all the cost (about half of it goes with -O0: 190 s -> ~100 s of CPU for both parts). The
#: flag changes only the backend's machine-code optimisation; the SPMD partitioning, the
#: collectives and the HLO of both twins are unchanged, and both twins get the same flag.
os.environ["XLA_FLAGS"] = (
    os.environ.get("XLA_FLAGS", "")
    + f" --xla_force_host_platform_device_count={NUM_DEVICES} {BACKEND_OPT}"
)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import envs_jax  # noqa: E402
from lyajax import algos, parallel  # noqa: E402
from lyajax.agents import onpolicy_common as common  # noqa: E402
from lyajax.distributions import gaussian_log_prob  # noqa: E402
from lyajax.losses import ppo as ppo_loss  # noqa: E402
from lyajax.train import off_policy, on_policy  # noqa: E402
from lyajax.types import Rollout, Transition  # noqa: E402


def max_diff(a, b) -> float:
    """Largest absolute difference over the float leaves of two pytrees."""
    leaves = zip(jax.tree.leaves(a), jax.tree.leaves(b))
    diffs = [
        float(np.max(np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64))))
        for x, y in leaves
        if not jnp.issubdtype(x.dtype, jax.dtypes.prng_key) and np.size(x)
    ]
    return max(diffs) if diffs else 0.0


def tiny_lac():
    env, params = envs_jax.make("cartpole-cost", max_steps=30)
    mod = algos.module("lac")
    cfg = mod.default_config("cartpole-cost")
    cfg = type(cfg)(**{**cfg.__dict__, "actor_hidden": (16, 16), "lyapunov_hidden": (16, 16)})
    agent = mod.make(env.obs_size, env.action_size, cfg)
    tcfg = off_policy.OffPolicyConfig(
        total_steps=120,
        steps_per_iter=20,
        grad_steps_per_iter=2,
        batch_size=16,
        warmup_steps=20,
        eval_every=60,
        eval_episodes=1,
        buffer_size=200,
        lr_decay=True,
    )
    return off_policy.make_train(env, params, agent, tcfg)


def tiny_ppo(num_envs: int):
    env, params = envs_jax.make("cartpole-cost", max_steps=30)
    mod = algos.module("ppo")
    cfg = mod.Config(hidden=(16, 16), num_epochs=2, num_minibatches=2)
    agent = mod.make(env.obs_size, env.action_size, cfg)
    tcfg = on_policy.OnPolicyConfig(
        num_envs=num_envs, unroll_length=8, total_steps=num_envs * 8 * 4, eval_every=2,
        eval_episodes=1,
    )  # fmt: skip
    return env, agent, on_policy.make_train(env, params, agent, tcfg)


def seed_checks(name: str, trainer, mesh, out: dict) -> None:
    """Unsharded train == sharded init+run (CLI path) == padded 3-seed run."""
    keys = jax.random.split(jax.random.key(7), NUM_DEVICES)
    ref_carry, ref_metrics = jax.jit(jax.vmap(trainer.train))(keys)
    init = parallel.shard_seeds(trainer.init, mesh)
    run = parallel.shard_seeds(lambda c: trainer.run(c, trainer.num_evals), mesh)
    run.compile(jax.eval_shape(jax.vmap(trainer.init), keys))
    carry, metrics = run(init(keys))
    out[f"{name}_metrics_diff"] = max_diff(ref_metrics, metrics)
    out[f"{name}_carry_diff"] = max_diff(ref_carry, carry)
    out[f"{name}_metric_spec"] = str(jax.tree.leaves(metrics)[0].sharding.spec)
    out[f"{name}_shape_equal"] = jax.tree.map(np.shape, ref_metrics) == jax.tree.map(
        np.shape, metrics
    )
    out[f"{name}_eval_return"] = float(np.mean(ref_metrics["eval/return"]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        carry3, metrics3 = run(init(keys[:3]))
    out[f"{name}_pad_warning"] = [str(w.message) for w in caught]
    out[f"{name}_pad_shape"] = list(np.shape(metrics3["eval/return"]))
    out[f"{name}_pad_diff"] = max_diff(jax.tree.map(lambda x: x[:3], ref_metrics), metrics3)
    try:
        parallel.shard_seeds(trainer.train, mesh, pad=False)(keys[:3])
        out[f"{name}_nopad_error"] = ""
    except ValueError as e:
        out[f"{name}_nopad_error"] = str(e)


def fake_rollout(env, agent, state, key, t_len: int, n: int) -> Rollout:
    """A [T, N] rollout with random observations and the agent's own extras."""
    k_obs, k_next, k_act, k_rew = jax.random.split(key, 4)
    obs = jax.random.normal(k_obs, (t_len, n, env.obs_size))
    keys = jax.random.split(k_act, t_len * n).reshape(t_len, n)
    act = jax.vmap(jax.vmap(agent.act, in_axes=(0, None, 0)), in_axes=(0, None, 0))
    action, extras = act(keys, state, obs)
    zeros = jnp.zeros((t_len, n))
    tr = Transition(
        obs=obs, action=action, reward=jax.random.normal(k_rew, (t_len, n)), cost=zeros,
        safety_cost=zeros, next_obs=jax.random.normal(k_next, (t_len, n, env.obs_size)),
        terminated=zeros, truncated=zeros.at[-1].set(1.0),
    )  # fmt: skip
    return Rollout(tr, extras, tr.next_obs[-1], jnp.float32(0.0), jnp.float32(0.0))


def collectives(hlo: str) -> dict:
    """Counts of the cross-device ops in a compiled program's HLO text."""
    ops = re.findall(r"\b(all-reduce|all-gather|all-to-all|collective-permute|reduce-scatter)"
                     r"(?:-start)?\(", hlo)  # fmt: skip
    return dict(collections.Counter(ops))


def grad_check(policy, rollout: Rollout, mesh, out: dict) -> None:
    """Gradient of the PPO clipped surrogate (a mean over the batch) on an env-split batch.

    The ``[T, N]`` batch is split over the devices along N; XLA must insert an all-reduce
    to average the per-shard gradient sums, and the result must equal the one-device one.
    """
    tr = rollout.transitions
    adv = tr.reward - tr.reward.mean()

    def loss(params, obs, action, old_log_prob, adv):
        mean, log_std = common.policy_apply(params, obs)
        log_prob = gaussian_log_prob(action, mean, log_std)
        return ppo_loss.policy_loss(log_prob, old_log_prob + 0.1 * adv, adv, 0.2)[0]

    args = (policy, tr.obs, tr.action, rollout.extras["log_prob"], adv)
    ref = jax.jit(jax.grad(loss))(*args)
    rep, split = parallel.replicated(mesh), parallel.rollout_shardings(rollout, mesh)
    in_sh = (rep, split.transitions.obs, split.transitions.action) + (split.transitions.reward,) * 2
    grad = jax.jit(jax.grad(loss), in_shardings=in_sh, out_shardings=rep)
    compiled = grad.lower(*args).compile()
    out["grad_collectives"] = collectives(compiled.as_text())
    out["grad_diff"] = max_diff(ref, compiled(*jax.device_put(args, in_sh)))
    out["grad_scale"] = max(float(jnp.max(jnp.abs(g))) for g in jax.tree.leaves(ref))


def env_checks(mesh, out: dict) -> None:
    """Env-sharded PPO update and env-sharded PPO training equal their unsharded runs."""
    n = 2 * NUM_DEVICES
    env, agent, trainer = tiny_ppo(n)
    state = agent.init(jax.random.key(1))
    rollout = fake_rollout(env, agent, state, jax.random.key(2), 16, n)
    update = lambda k, s, r: agent.update(k, s, r, jnp.float32(1.0))
    key = jax.random.key(3)
    ref_state, ref_metrics = jax.jit(update)(key, state, rollout)
    rep = parallel.replicated(mesh)
    sharded = jax.jit(
        update, in_shardings=(rep, rep, parallel.rollout_shardings(rollout, mesh)),
        out_shardings=rep,
    )  # fmt: skip
    placed = jax.device_put(rollout, parallel.rollout_shardings(rollout, mesh))
    out["update_input_spec"] = str(placed.transitions.obs.sharding.spec)
    compiled = sharded.lower(key, state, placed).compile()
    out["update_collectives"] = collectives(compiled.as_text())
    new_state, metrics = compiled(key, state, placed)
    out["update_params_diff"] = max_diff(ref_state.params, new_state.params)
    out["update_metrics_diff"] = max_diff(ref_metrics, metrics)
    out["update_params_scale"] = max_diff(ref_state.params, state.params)

    grad_check(state.params["policy"], rollout, mesh, out)

    key = jax.random.key(4)
    ref_carry, ref_m = jax.jit(trainer.train)(key)
    train = parallel.shard_envs(trainer.train, mesh)
    out["train_env_collectives"] = collectives(train.compile(key).as_text())
    carry, m = train(key)
    out["train_env_spec"] = str(carry.env_state.obs.sharding.spec)
    out["train_env_metrics_diff"] = max_diff(ref_m, m)
    out["train_env_params_diff"] = max_diff(ref_carry.agent_state.params, carry.agent_state.params)
    try:
        parallel.shard_envs(tiny_ppo(6)[2].train, mesh)(key)
        out["odd_envs_error"] = ""
    except ValueError as e:
        out["odd_envs_error"] = str(e)


def main(path: str) -> None:
    out: dict = {"num_devices": jax.device_count()}
    mesh = parallel.make_mesh("all")
    out["mesh_size"] = int(mesh.devices.size)
    try:
        parallel.make_mesh(NUM_DEVICES + 1)
        out["too_many_error"] = ""
    except ValueError as e:
        out["too_many_error"] = str(e)
    which = sys.argv[2] if len(sys.argv) > 2 else "lac,ppo,env"
    if "lac" in which:
        seed_checks("lac", tiny_lac(), mesh, out)
    if "ppo" in which:
        seed_checks("ppo", tiny_ppo(2)[2], mesh, out)
    if "env" in which:
        env_checks(mesh, out)
    with open(path, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1])
