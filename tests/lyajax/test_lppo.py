"""LPPO: the alpha3 schedule of eq. (4-13) step by step (both rules), the eq. (4-12) term
and its stop-gradients, config validation, and the projected multiplier."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax.agents import lppo
from lyajax.losses import lyapunov as LY
from tests.lyajax.fakes import fake_rollout


def _run_schedule(rule, sums, ep_costs, ended, alpha3=1e-9, bound=0.2):
    a, m = jnp.float32(alpha3), jnp.float32(0.0)
    out = []
    for s, e, n in zip(sums, ep_costs, ended):
        if rule == "thesis":
            a = LY.alpha3_thesis(a, jnp.float32(s) > 0, bound)
        else:
            a, m = LY.alpha3_code(a, m, jnp.float32(e), jnp.float32(n), bound)
        out.append(float(a))
    return out


def test_alpha3_thesis_rule_step_by_step():
    sums = [0.0, 3.0, 3.0, 0.0, 1.0]
    got = _run_schedule("thesis", sums, [0] * 5, [0] * 5)
    expected, a = [], 1e-9
    for s in sums:  # eq. (4-13) written out
        a = min((1.5 if s > 0 else 1.01) * a, 0.2)
        expected.append(a)
    np.testing.assert_allclose(got, expected, rtol=1e-5)


def test_alpha3_is_capped_at_the_bound():
    got = _run_schedule("thesis", [1.0] * 80, [0] * 80, [0] * 80)
    assert got[-1] == pytest.approx(0.2)
    assert max(got) <= 0.2 + 1e-7
    # 1e-9 * 1.5^k reaches 0.2 after ceil(log(2e8)/log(1.5)) = 48 steps
    assert got[46] < 0.2 and got[47] == pytest.approx(0.2)


def test_alpha3_code_rule_step_by_step():
    # episode costs: new max (x1.5 and x1.01), equal (x1.01 only), none ended, lower, new max
    ep = [2.0, 2.0, 9.0, 1.0, 3.0]
    ended = [1, 1, 0, 2, 1]
    got = _run_schedule("code", [1.0] * 5, ep, ended)
    a, m, expected = 1e-9, 0.0, []
    for e, n in zip(ep, ended):
        if n > 0 and e > m:
            m, a = e, min(1.5 * a, 0.2)
        a = min(1.01 * a, 0.2)
        expected.append(a)
    np.testing.assert_allclose(got, expected, rtol=1e-5)
    assert expected[2] == pytest.approx(expected[1] * 1.01)  # 9.0 ignored: no episode ended


def delta(r, l_s, l_next, b, alpha3, clip_eps=None):
    """LPPO's eq. (4-12) term: the policy-gradient form of the one decrease condition."""
    return LY.decrease_condition(l_next, l_s, b, alpha3, ratio=r, clip_eps=clip_eps)


def test_lyapunov_delta_value_and_stop_gradients():
    r = jnp.array([1.0, 2.0])
    l_s, l_next, b = jnp.array([1.0, 3.0]), jnp.array([2.0, 1.0]), jnp.array([0.5, 1.0])
    d = delta(r, l_s, l_next, b, 0.5)
    assert float(d) == pytest.approx(np.mean([1 * 2 - 1 + 0.25, 2 * 1 - 3 + 0.5]))
    g_r, g_ls, g_ln = jax.grad(delta, argnums=(0, 1, 2))(r, l_s, l_next, b, 0.5)
    np.testing.assert_allclose(np.asarray(g_r), np.asarray(l_next) / 2)  # only r carries grad
    assert np.all(np.asarray(g_ls) == 0) and np.all(np.asarray(g_ln) == 0)


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("alpha3_max", 1e-10, "alpha3_max"),  # bound below the initial alpha3
        ("alpha3_init", 0.0, "alpha3_init"),
        ("alpha3_rule", "fast", "alpha3_rule"),
        ("lyapunov_target", "q", "lyapunov_target"),
        ("lagrange_lr", -1.0, "lagrange_lr"),
        ("clip_eps", 1.2, "clip_eps"),
    ],
)
def test_bad_config(field, value, match):
    with pytest.raises(ValueError, match=match):
        lppo.Config(**{field: value})


def test_default_config_table_5_1():
    assert lppo.default_config("point-circle").alpha3_max == 0.8
    assert lppo.default_config("quadrotor-safe").alpha3_max == 0.2
    assert lppo.default_config("point-circle").lyapunov_target == "cost"


@pytest.mark.parametrize(
    "variant", [{}, {"lyapunov_net": "policy_head", "lyapunov_target": "value"}]
)
def test_update_moves_duals(variant):
    cfg = dataclasses.replace(lppo.Config(), num_minibatches=4, num_epochs=1, **variant)
    agent = lppo.make(3, 2, cfg)
    state = agent.init(jax.random.key(0))
    rollout = fake_rollout(jax.random.key(1))
    new, metrics = jax.jit(agent.update)(jax.random.key(2), state, rollout, jnp.float32(1.0))
    assert float(new.duals["alpha3"]) == pytest.approx(1.5e-9)  # safety cost > 0 in rollout
    assert float(new.duals["lagrange_multiplier"]) >= 0.0
    for k in ("train/lyapunov_loss", "train/lyapunov_delta", "train/alpha3"):
        assert np.isfinite(float(metrics[k]))


def test_clipped_lyapunov_ratio_by_hand():
    # r outside [0.8, 1.2]: the pessimistic bound max(r L', clip(r) L') of a MINIMISED term
    r = jnp.array([0.5, 1.5, 1.1, 0.5])
    l_next = jnp.array([2.0, 2.0, 2.0, -1.0])
    l_s, b = jnp.zeros(4), jnp.zeros(4)
    d = delta(r, l_s, l_next, b, 0.0, clip_eps=0.2)
    # 0.5*2 -> clipped 0.8*2 (no grad); 1.5*2 kept (grad); 1.1*2 kept; 0.5*-1 kept (grad)
    assert float(d) == pytest.approx(np.mean([1.6, 3.0, 2.2, -0.5]))
    g = jax.grad(lambda rr: delta(rr, l_s, l_next, b, 0.0, clip_eps=0.2))(r)
    np.testing.assert_allclose(np.asarray(g), np.array([0.0, 2.0, 2.0, -1.0]) / 4)
    # without clip_eps, eq. (4-12) as written
    d0 = delta(r, l_s, l_next, b, 0.0)
    assert float(d0) == pytest.approx(np.mean(np.asarray(r * l_next)))


def test_log_adam_multiplier_is_a_parameter():
    cfg = dataclasses.replace(
        lppo.Config(), num_minibatches=4, num_epochs=1, lagrange_update="log_adam"
    )
    agent = lppo.make(3, 2, cfg)
    state = agent.init(jax.random.key(0))
    assert float(state.params[lppo.LOG_LAGRANGE]) == pytest.approx(0.0)  # log(lambda_0 = 1)
    rollout = fake_rollout(jax.random.key(1))
    new, metrics = jax.jit(agent.update)(jax.random.key(2), state, rollout, jnp.float32(1.0))
    log_lam = float(new.params[lppo.LOG_LAGRANGE])
    assert log_lam != 0.0  # the joint Adam moved log lambda
    assert float(new.duals["lagrange_multiplier"]) == pytest.approx(np.exp(log_lam), rel=1e-6)
    assert float(metrics["train/lagrange_multiplier"]) == pytest.approx(np.exp(log_lam), rel=1e-6)


def test_clipped_ratio_update_runs():
    cfg = dataclasses.replace(
        lppo.Config(), num_minibatches=4, num_epochs=2, clip_lyapunov_ratio=True
    )
    agent = lppo.make(3, 2, cfg)
    state = agent.init(jax.random.key(0))
    new, metrics = jax.jit(agent.update)(
        jax.random.key(2), state, fake_rollout(jax.random.key(1)), jnp.float32(1.0)
    )
    assert np.isfinite(float(metrics["train/lyapunov_delta"]))
    assert float(new.duals["lagrange_multiplier"]) >= 0.0


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"lagrange_update": "adam"}, "lagrange_update"),
        ({"lagrange_update": "log_adam", "lagrange_init": 0.0}, "lagrange_init"),
    ],
)
def test_bad_lagrange_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        lppo.Config(**kwargs)
