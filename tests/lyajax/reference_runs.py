"""Tiny deterministic training runs of every algorithm, recorded as reference arrays.

:func:`run` trains one algorithm for a few hundred env steps on ``cartpole-safe`` (CPU,
small networks, one seed) and returns every leaf of the final agent state and every
metric, keyed by its ``jax.tree_util.keystr`` path. ``test_reference_outputs.py``
compares them bit for bit with ``data/reference_<algo>.npz``, so a refactor that is meant
to change no number is checked to change none.

XLA:CPU picks its kernels by the host CPU's vector units, so another CPU model rounds
differently in the last bits. The files in ``data/`` were recorded on the first 2-core dev
box (jax 0.10.2, 2026-12-16); a machine of another kind keeps its own bit-for-bit set in
``data/<machine_tag()>/`` (CPU model, widest vector unit, jax version). Where a machine has
no set of its own, the update outputs are compared with ``data/`` within
:data:`FOREIGN_RTOL` of each array's scale, and the training runs (whose few hundred steps
amplify last-bit differences) are skipped. Regenerate (only when a change of numbers is
intended, and say so in the commit; every recorded machine's set must then be redone on
that machine) with::

    .venv/bin/python -m tests.lyajax.reference_runs            # data/
    .venv/bin/python -m tests.lyajax.reference_runs --machine  # data/<machine_tag()>/
"""

from __future__ import annotations

import dataclasses
import platform
import re
import sys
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


#: Relative tolerance (of each array's largest magnitude) of the update outputs on a
#: machine without its own references. One update on another CPU (an AVX-512 AMD EPYC
#: against the first dev box, jax 0.10.2) moved LAC, LSAC and LPPO arrays by < 3e-5 of
#: their scale and LCPO's policy by up to 3e-3 (its conjugate-gradient step amplifies).
FOREIGN_RTOL = 1e-2

#: Updates that take a discrete decision, so that another CPU's last bits can change the
#: result by more than any tolerance: skipped on a machine without its own references.
FOREIGN_DISCRETE = {
    "cpo": "its backtracking line search took another step on another CPU (step fraction "
    "0.41 on the first dev box, 0.18 on an AVX-512 AMD EPYC, jax 0.10.2): no tolerance "
    "compares the two",
}


def _cpu_model() -> str:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or platform.machine()
    found = re.search(r"^model name\s*:\s*(.+)$", text, re.M)
    flags = re.search(r"^flags\s*:\s*(.+)$", text, re.M)
    have = set(flags.group(1).split()) if flags else set()
    vector = next((f for f in ("avx512f", "avx2", "avx") if f in have), "novec")
    return f"{found.group(1) if found else platform.machine()} {vector}"


def machine_tag() -> str:
    """This machine's reference-set name: CPU model, widest vector unit, jax version."""
    raw = f"{_cpu_model()} jax{jax.__version__}"
    return re.sub(r"[^a-z0-9.]+", "-", raw.lower()).strip("-")


def path(algo: str, kind: str = "train", tag: str | None = None) -> Path:
    """The reference file of ``algo``; ``tag``: a machine's own set (``data/<tag>/``)."""
    return (DATA / tag if tag else DATA) / f"reference_{kind}_{algo}.npz"


def reference(algo: str, kind: str) -> tuple[Path, bool]:
    """``(file, exact)``: this machine's own set (bit for bit) if it has one, else ``data/``
    (``exact`` False: compare within :data:`FOREIGN_RTOL`)."""
    own = path(algo, kind, machine_tag())
    return (own, True) if own.is_file() else (path(algo, kind), False)


if __name__ == "__main__":
    tag = machine_tag() if "--machine" in sys.argv[1:] else None
    (DATA / tag if tag else DATA).mkdir(exist_ok=True)
    for name in ALGOS:
        for kind, fn in (("update", run_update), ("train", run)):
            arrays = fn(name)
            np.savez_compressed(path(name, kind, tag), **arrays)
            print(kind, name, len(arrays), "arrays", "->", path(name, kind, tag))
