"""Tiny deterministic training runs of every algorithm, recorded as reference arrays.

:func:`run` trains one algorithm for a few hundred env steps on ``cartpole-safe`` (CPU,
small networks, one seed) and returns every leaf of the final agent state and every
metric, keyed by its ``jax.tree_util.keystr`` path. ``test_reference_outputs.py``
compares them bit for bit with ``data/reference_<algo>.npz``, so a refactor that is meant
to change no number is checked to change none. Regenerate (only when a change of numbers
is intended, and say so in the commit) with::

    .venv/bin/python -m tests.lyajax.reference_runs
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import envs_jax
from lyajax import algos
from lyajax.train.off_policy import OffPolicyConfig
from lyajax.train.on_policy import OnPolicyConfig

DATA = Path(__file__).parent / "data"
ENV = "cartpole-safe"

OFF_POLICY = OffPolicyConfig(
    num_envs=2, total_steps=240, steps_per_iter=20, grad_steps_per_iter=2, batch_size=16,
    buffer_size=240, warmup_steps=40, eval_every=120, eval_episodes=1, edge_buffer_size=64,
    edge_batch_size=8, edge_min_size=4,
)  # fmt: skip
ON_POLICY = OnPolicyConfig(
    num_envs=2, unroll_length=32, total_steps=256, eval_every=128, eval_episodes=1,
    eval_max_steps=50,
)  # fmt: skip

#: Small networks per algorithm (fields of the agent's Config).
TINY = {
    "sac": dict(hidden=(8,)),
    "lac": dict(actor_hidden=(8,), lyapunov_hidden=(8,), lyapunov_features=4),
    "lsac": dict(actor_hidden=(8,), critic_hidden=(8,), safety_hidden=(8,)),
    "ssac": dict(actor_hidden=(8,), critic_hidden=(8,), safety_hidden=(8,)),
    "ddpg": dict(actor_hidden=(8,), critic_hidden=(8,)),
    "lddpg": dict(actor_hidden=(8,), critic_hidden=(8,), lyapunov_hidden=(8,)),
    "ppo": dict(hidden=(8,), num_minibatches=4, num_epochs=2),
    "lppo": dict(hidden=(8,), num_minibatches=4, num_epochs=2),
    "sppo": dict(hidden=(8,), num_minibatches=4, num_epochs=2),
    "cpo": dict(policy_hidden=(8,), value_hidden=(8,), safety_hidden=(8,), critic_steps=2),
    "lcpo": dict(policy_hidden=(8,), value_hidden=(8,), safety_hidden=(8,), critic_steps=2),
}
ALGOS = tuple(sorted(TINY))


def _flat(tree, prefix: str) -> dict[str, np.ndarray]:
    out = {}
    for path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]:
        if jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
            leaf = jax.random.key_data(leaf)
        out[prefix + jax.tree_util.keystr(path)] = np.asarray(leaf)
    return out


def run(algo: str) -> dict[str, np.ndarray]:
    """Final agent state and metrics of the tiny run of ``algo`` (module docstring)."""
    mod = algos.module(algo)
    env, params = envs_jax.make(ENV)
    cfg = dataclasses.replace(mod.default_config(ENV), **TINY[algo])
    agent = mod.make(env.obs_size, env.action_size, cfg)
    family = mod.FAMILY
    if family == "off_policy":
        from lyajax.train.off_policy import make_train

        loop = OFF_POLICY
    else:
        from lyajax.train.on_policy import make_train

        loop = ON_POLICY
    trainer = make_train(env, params, agent, loop)
    carry, metrics = jax.jit(trainer.train)(jax.random.key(0))
    return _flat(carry, "carry") | _flat(metrics, "metrics")


def _transitions(key, lead: tuple, obs_size: int, action_size: int):
    from lyajax.types import Transition

    k = jax.random.split(key, 6)
    u = lambda kk, shape: jax.random.uniform(kk, lead + shape, minval=-1.0, maxval=1.0)
    return Transition(
        obs=u(k[0], (obs_size,)), action=u(k[1], (action_size,)),
        reward=u(k[2], ()), cost=abs(u(k[3], ())), safety_cost=abs(u(k[4], ())) * (u(k[4], ()) > 0),
        next_obs=u(k[5], (obs_size,)), terminated=jnp.zeros(lead), truncated=jnp.zeros(lead),
    )  # fmt: skip


def _run_program(program, key):
    return jax.jit(program)(key)


def run_update(algo: str, flatten: bool = True):
    """Agent state after ``init`` and one ``update`` call on a fixed synthetic batch.

    The fast counterpart of :func:`run` (no trainer: one small jitted program).
    """
    from lyajax.types import OffPolicyBatch, Rollout

    mod = algos.module(algo)
    obs_size, action_size = 4, 1
    cfg = dataclasses.replace(mod.default_config(ENV), **TINY[algo])
    agent = mod.make(obs_size, action_size, cfg)
    k_init, k_data, k_upd = jax.random.split(jax.random.key(1), 3)
    if mod.FAMILY == "off_policy":
        k_main, k_edge = jax.random.split(k_data)
        main = _transitions(k_main, (16,), obs_size, action_size)
        edge = _transitions(k_edge, (8,), obs_size, action_size)
        batch = OffPolicyBatch(main, edge, jnp.ones((), bool))
    else:
        tr = _transitions(k_data, (16, 2), obs_size, action_size)
        extras = {"log_prob": -abs(tr.reward), "mean": tr.action, "log_std": 0 * tr.action}
        batch = Rollout(tr, extras, tr.next_obs[-1], jnp.float32(0.5), jnp.float32(1.0))

    def program(key):
        return agent.update(key, agent.init(k_init), batch, 0.5)

    state, metrics = _run_program(program, k_upd)
    return _flat(state, "state") | _flat(metrics, "metrics") if flatten else (state, metrics)


def path(algo: str, kind: str = "train") -> Path:
    return DATA / f"reference_{kind}_{algo}.npz"


if __name__ == "__main__":
    DATA.mkdir(exist_ok=True)
    for name in ALGOS:
        for kind, fn in (("update", run_update), ("train", run)):
            arrays = fn(name)
            np.savez_compressed(path(name, kind), **arrays)
            print(kind, name, len(arrays), "arrays")
