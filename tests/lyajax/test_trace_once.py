"""The TraceOnce env wrapper the trainers apply (``lyajax.train.trace_once``), and the
layering it serves: agents, losses and trainers import nothing of ``envs_jax``."""

import pathlib
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
import lyajax
from lyajax.train.trace_once import TraceOnce, trace_once

KEY = jax.random.key(0)


@pytest.fixture(scope="module")
def cartpole():
    """cartpole-safe without actuation noise, raw (no TimeLimit)."""
    env, params = envs_jax.make("cartpole-safe", force_noise=0.0)
    return env.unwrapped, params


def test_trace_once_traces_each_call_site_once_and_changes_no_number(cartpole):
    """Two vmapped call sites (different batch sizes) in one traced program: the raw env's
    step runs its Python twice, the TraceOnce wrapper's once; steps, resets and forwarded
    attributes equal the raw env's."""
    env, params = cartpole
    calls = {"n": 0}

    class Counting(envs_jax.wrappers.Wrapper):
        def step(self, key, state, action, params):
            calls["n"] += 1
            return self.env.step(key, state, action, params)

    def two_sites(e):
        def program(key):
            out = []
            for n in (3, 5):  # e.g. a training rollout and an evaluation
                keys = jax.random.split(key, n)
                st = jax.vmap(e.reset, in_axes=(0, None))(keys, params)
                st = jax.vmap(e.step, in_axes=(0, 0, 0, None))(keys, st, jnp.ones((n, 1)), params)
                out.append(st.obs)
            return out

        calls["n"] = 0
        result = jax.jit(program)(KEY)
        return calls["n"], result

    n_raw, raw = two_sites(Counting(env))
    n_once, once = two_sites(TraceOnce(Counting(env)))
    assert (n_raw, n_once) == (2, 1)
    for a, b in zip(raw, once):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    wrapped = trace_once(env)
    assert trace_once(wrapped) is wrapped
    assert (wrapped.obs_size, wrapped.action_size, wrapped.unwrapped) == (
        env.obs_size,
        env.action_size,
        env,
    )


@pytest.mark.parametrize("package", ["agents", "losses", "train"])
def test_agents_losses_and_trainers_never_import_envs_jax(package):
    root = pathlib.Path(lyajax.__file__).parent / package
    for path in sorted(root.glob("*.py")):
        found = re.findall(r"^\s*(?:from|import) envs_jax\b.*$", path.read_text(), re.M)
        assert not found, (path.name, found)


@pytest.mark.parametrize("leaf", ["types.py", "validation.py", "metrics.py", "hparams.py"])
def test_leaf_modules_import_no_other_lyajax_module(leaf):
    text = (pathlib.Path(lyajax.__file__).parent / leaf).read_text()
    assert not re.findall(r"^\s*(?:from|import) (?:lyajax|envs_jax)\b.*$", text, re.M)


def test_agents_import_nothing_from_the_trainers():
    root = pathlib.Path(lyajax.__file__).parent / "agents"
    for path in sorted(root.glob("*.py")):
        imports = re.findall(r"^\s*(?:from|import) lyajax\.train\b.*$", path.read_text(), re.M)
        assert not imports, (path.name, imports)
