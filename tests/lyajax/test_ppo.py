"""PPO losses by hand, config validation, and PPO/SPPO agent plumbing."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import algos
from lyajax.agents import ppo, sppo
from lyajax.losses import ppo as L
from tests.lyajax.fakes import fake_rollout


def test_clipped_surrogate_by_hand():
    r = jnp.array([0.5, 0.9, 1.0, 1.3, 1.3, 0.7])
    adv = jnp.array([1.0, 1.0, -2.0, 1.0, -1.0, -1.0])
    # eps 0.2: min(r A, clip(r, 0.8, 1.2) A)
    expected = [
        min(0.5, 0.8),  # 0.5
        min(0.9, 0.9),  # 0.9
        -2.0,
        min(1.3, 1.2),  # 1.2 (clipped above for A > 0)
        min(-1.3, -1.2),  # -1.3 (unclipped is worse for A < 0)
        min(-0.7, -0.8),  # -0.8
    ]
    np.testing.assert_allclose(np.asarray(L.clipped_surrogate(r, adv, 0.2)), expected, rtol=1e-6)


def test_policy_loss_gradient_vanishes_in_clipped_region():
    old = jnp.zeros(2)
    adv = jnp.array([1.0, -1.0])
    grad = jax.grad(lambda lp: L.policy_loss(lp, old, adv, 0.2)[0])
    # r = e^0.5 > 1.2 with A > 0: clipped, no gradient; with A < 0 the unclipped branch is live
    g = grad(jnp.array([0.5, 0.5]))
    assert g[0] == 0.0
    assert g[1] == pytest.approx(0.5 * np.exp(0.5), rel=1e-5)
    # old log-prob and advantages carry no gradient
    g_old = jax.grad(lambda o: L.policy_loss(jnp.zeros(2), o, adv, 0.2)[0])(old)
    assert np.all(np.asarray(g_old) == 0.0)


def test_value_loss_clipped_by_hand():
    pred = jnp.array([1.5, 0.0])
    old = jnp.array([1.0, 0.0])
    target = jnp.array([3.0, 1.0])
    # sample 0: unclipped err (1.5-3)^2 = 2.25; clipped pred 1.2 -> 3.24; max = 3.24
    # sample 1: 1 both ways
    assert float(L.value_loss(pred, old, target, 0.2, clip=True)) == pytest.approx(
        0.5 * (3.24 + 1.0) / 2, rel=1e-6
    )
    assert float(L.value_loss(pred, old, target, 0.2, clip=False)) == pytest.approx(
        0.5 * (2.25 + 1.0) / 2, rel=1e-6
    )


@pytest.mark.parametrize(
    "field,value",
    [
        ("clip_eps", 0.0),
        ("clip_eps", 1.0),
        ("clip_eps", -0.1),
        ("gamma", 1.5),
        ("gae_lambda", -0.1),
        ("num_minibatches", 0),
        ("num_epochs", 0),
        ("learning_rate", 0.0),
        ("hidden", ()),
        ("activation", "swish"),
    ],
)
def test_bad_config_rejected_naming_field(field, value):
    with pytest.raises(ValueError, match=field):
        ppo.Config(**{field: value})


def test_registry_entries():
    for name in ("ppo", "lppo", "sppo"):
        mod = algos.module(name)
        assert mod.FAMILY == "on_policy"
        cfg = mod.default_config("point-circle")
        assert isinstance(cfg, mod.Config)
        hp = cfg.hparams()
        assert all(jnp.asarray(x).dtype == jnp.float32 for x in hp)
    assert ppo.default_config("quadrotor-safe").num_minibatches == 16  # Table 5-1
    assert ppo.default_config("quadrotor-safe").learning_rate == 1e-3


@pytest.mark.parametrize("module", [ppo, sppo])
def test_update_runs_and_changes_params(module):
    cfg = dataclasses.replace(module.Config(), num_minibatches=4, num_epochs=2)
    agent = module.make(3, 2, cfg)
    state = agent.init(jax.random.key(0))
    key = jax.random.key(1)
    rollout = fake_rollout(key)
    # actions and log-probs from the current policy, as the trainer collects them
    obs = rollout.transitions.obs
    acts, extras = jax.vmap(jax.vmap(agent.act, (0, None, 0)), (0, None, 0))(
        jax.random.split(key, 8 * 4).reshape(8, 4), state, obs
    )
    tr = rollout.transitions._replace(action=acts)
    rollout = rollout._replace(transitions=tr, extras=extras)
    new, metrics = jax.jit(agent.update)(key, state, rollout, jnp.float32(1.0))
    assert all(np.isfinite(np.asarray(v)) for v in metrics.values())
    assert int(new.num_updates) == 1
    moved = jax.tree.map(lambda a, b: jnp.any(a != b), new.params, state.params)
    assert any(bool(x) for x in jax.tree.leaves(moved))
    if module is sppo:
        assert "train/lagrange_multiplier" in metrics
        assert float(new.duals["lagrange_multiplier"]) >= 0.0


def test_minibatch_count_must_divide_batch():
    cfg = dataclasses.replace(ppo.Config(), num_minibatches=5)
    agent = ppo.make(3, 2, cfg)
    state = agent.init(jax.random.key(0))
    with pytest.raises(ValueError, match="num_minibatches = 5 does not divide.*32"):
        agent.update(jax.random.key(1), state, fake_rollout(jax.random.key(2)), 1.0)


def test_sppo_safety_surrogate_clip_variant():
    r = jnp.array([1.5, 0.5])
    adv = jnp.array([1.0, 1.0])
    assert float(sppo.safety_surrogate(r, adv, 0.2, False)) == pytest.approx(1.0)
    # pessimistic (cost): max(r A, clip(r) A) = [1.5, 0.8]
    assert float(sppo.safety_surrogate(r, adv, 0.2, True)) == pytest.approx(1.15)
