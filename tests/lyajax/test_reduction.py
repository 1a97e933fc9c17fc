"""Group lasso of chapter 7: the regulariser, the proximal step by hand, compression ratios,
and the agent wrapper on a DDPG update."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import reduction as R
from lyajax.types import Agent

W = np.array([[3.0, 0.0], [4.0, 0.5]], np.float32)  # columns: norms 5, 0.5; rows: 3, sqrt(16.25)


def _layers(*ws):
    return [{"w": jnp.asarray(w), "b": jnp.ones(w.shape[1])} for w in ws]


def test_regulariser_by_hand():
    params = _layers(np.eye(2), W, np.eye(2))  # only the middle layer counts by default
    r = R.group_lasso(params, 0.1, 0.2)
    assert float(r) == pytest.approx(0.1 * (5 + 0.5) + 0.2 * (3 + np.sqrt(16.25)), rel=1e-6)
    assert float(R.group_lasso(params, 0.1, 0.2, layers=[0])) == pytest.approx(0.1 * 2 + 0.2 * 2)
    # its gradient w.r.t. a column is lambda1 times the unit column (plus the row terms)
    g = jax.grad(lambda w: R.group_lasso(_layers(np.eye(2), w, np.eye(2)), 1.0, 0.0))(
        jnp.asarray(W)
    )
    np.testing.assert_allclose(g[:, 0], W[:, 0] / 5.0, rtol=1e-6)


def test_proximal_step_by_hand_gives_exact_zeros():
    # columns with t1 = 1: col 0 x (1 - 1/5) = [2.4, 3.2]; col 1 (norm 0.5 <= 1) -> 0;
    # then rows with t2 = 1: [2.4, 0] x (1 - 1/2.4), [3.2, 0] x (1 - 1/3.2)
    out = R.prox_matrix(jnp.asarray(W), 1.0, 1.0)
    np.testing.assert_allclose(out, [[1.4, 0.0], [2.2, 0.0]], rtol=1e-6)
    assert np.all(np.asarray(out)[:, 1] == 0.0)  # exactly zero, not small
    params = R.prox_group_lasso(_layers(np.eye(2), W, np.eye(2)), 10.0, 10.0, step=0.1)
    np.testing.assert_allclose(params[1]["w"], out, rtol=1e-6)
    np.testing.assert_array_equal(params[0]["w"], np.eye(2))  # first/last untouched
    np.testing.assert_array_equal(params[1]["b"], np.ones(2))  # biases untouched
    assert [float(c) for c in R.compression(params)] == [0.5, 0.5, 0.5]


def test_lambda_zero_is_the_identity_and_compresses_nothing():
    rng = np.random.default_rng(0)
    sizes = [4, 32, 32, 16, 1]
    actor = [{"w": rng.normal(0, 0.3, (i, o)).astype(np.float32), "b": np.zeros(o, np.float32)}
             for i, o in zip(sizes[:-1], sizes[1:], strict=True)]  # fmt: skip
    prox = jax.jit(R.prox_group_lasso)
    same = prox(actor, 0.0, 0.0, 1e-3)
    for a, b in zip(actor, same, strict=True):
        np.testing.assert_array_equal(a["w"], b["w"])
    assert all(float(c) == 0.0 for c in R.compression(same))
    assert R.middle_layers(len(actor)) == (1, 2)
    big = prox(actor, 1e3, 0.0, 1.0)  # every column shrunk to zero
    assert [float(c) for c in R.compression(big)] == [0.0, 1.0, 1.0, 0.0]


class _Hp(NamedTuple):
    lr_actor: jax.Array


class _State(NamedTuple):
    actor: list
    hparams: _Hp


def _toy_agent():
    """An agent whose update only counts (the wrapper's logic does not depend on DDPG's)."""
    rng = np.random.default_rng(0)
    sizes = [4, 16, 16, 8, 1]
    weights = [rng.normal(0, 0.3, (i, o)).astype(np.float32)
               for i, o in zip(sizes[:-1], sizes[1:], strict=True)]  # fmt: skip

    def init(key, hparams=None):
        actor = [{"w": jnp.asarray(w), "b": jnp.zeros(w.shape[1])} for w in weights]
        return _State(actor, _Hp(jnp.float32(0.05)))

    def act(key, st, obs, deterministic=False):
        return jnp.tanh(obs @ st.actor[0]["w"] @ st.actor[1]["w"])[:1], {}

    def update(key, st, batch, lr_scale=1.0):
        return st, {"train/actor_loss": jnp.float32(0.0)}

    return Agent(init=init, act=act, update=update)


def test_wrapper_applies_the_prox_per_update_and_vmaps_over_penalties():
    agent = R.with_group_lasso(_toy_agent(), (0.0, 0.0))
    lam = jnp.array([[0.0, 0.0], [40.0, 0.0]])  # step 0.05 x 0.5: column threshold 1.0

    @jax.jit
    def two_updates(key):
        st = agent.init(key)
        sts = jax.vmap(lambda lm: st._replace(lambdas=lm))(lam)
        return st, jax.vmap(lambda s: agent.update(key, s, None, 0.5))(sts)

    st0, (st, metrics) = two_updates(jax.random.key(0))
    comp = np.asarray(metrics["train/actor_compression"])
    assert comp[0] == 0.0 and comp[1] > 0.0
    assert "train/actor_loss" in metrics  # the inner metrics are kept
    # the same as one prox step with the actor's lr x lr_scale, by hand
    expect = R.prox_group_lasso(st0.actor, 40.0, 0.0, 0.05 * 0.5)
    for i in (1, 2):
        np.testing.assert_allclose(st.inner.actor[i]["w"][1], expect[i]["w"], rtol=1e-6)
        np.testing.assert_array_equal(st.inner.actor[i]["w"][0], st0.actor[i]["w"])
    middle = [np.asarray(st.inner.actor[i]["w"][1]) for i in (1, 2)]
    assert comp[1] == pytest.approx(sum((m == 0).sum() for m in middle) / (16 * 16 + 16 * 8))
    action = agent.act(None, jax.tree.map(lambda x: x[1], st), jnp.ones(4), True)[0]
    assert action.shape == (1,)


def test_ddpg_group_lasso_option():
    from lyajax.agents import ddpg
    from lyajax.overrides import parse_sets
    from lyajax.types import OffPolicyBatch, Transition

    base = ddpg.default_config("cartpole-cost")
    assert base.group_lasso == (0.0, 0.0)
    changes, _ = parse_sets(["group_lasso=0.5,0.25"], {"agent": base})
    assert changes["agent"]["group_lasso"] == (0.5, 0.25)
    for bad in ((-1.0, 0.0), (0.1,), (float("nan"), 0.0)):
        with pytest.raises(ValueError, match="group_lasso"):
            ddpg.Config(group_lasso=bad)
    cfg = ddpg.Config(actor_hidden=(16, 16, 8), critic_hidden=(8,), lr_actor=0.05,
                      group_lasso=(40.0, 0.0))  # fmt: skip
    agent = ddpg.make(4, 1, cfg)
    sizes = {"obs": (8, 4), "action": (8, 1), "next_obs": (8, 4)}
    keys = jax.random.split(jax.random.key(1), len(Transition._fields))
    tr = Transition(*(jax.random.normal(k, sizes.get(f, (8,)))
                      for k, f in zip(keys, Transition._fields, strict=True)))  # fmt: skip
    batch = OffPolicyBatch(tr, tr, jnp.zeros((), bool), None)
    st, metrics = jax.jit(lambda k: agent.update(k, agent.init(k), batch))(jax.random.key(0))
    zero = [float(c) for c in R.compression(st.actor)]
    assert zero[0] == 0.0 and zero[-1] == 0.0 and zero[1] > 0.0  # middle layers only
    assert float(metrics[R.COMPRESSION]) == pytest.approx(R.zero_share(st.actor))
