"""Point-Circle (thesis §5-1-2): kinematics, eqs. (5-4)/(5-5) by hand, NaN, shape, disturbance."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.base import f32


@pytest.fixture(scope="module")
def pc():
    """(TimeLimit-wrapped env, unwrapped env, params, jitted unwrapped step)."""
    wrapped, params = envs_jax.make("point-circle")
    env = wrapped.unwrapped
    return wrapped, env, params, jax.jit(env.step)


def _at(env, params, x, y, heading):
    st = env.reset(jax.random.key(0), params)
    return st._replace(sim=f32([x, y, heading]))


def test_kinematics_and_reward_by_hand(pc):
    _, env, params, step = pc
    st = step(jax.random.key(0), _at(env, params, 1.0, 2.0, 0.1), f32([0.5, 0.4]), params)
    heading = 0.1 + 0.4 * 0.25  # turn scaled to ±0.25 rad
    dx, dy = math.cos(heading) * 0.5, math.sin(heading) * 0.5
    x, y = 1.0 + dx, 2.0 + dy
    np.testing.assert_allclose(
        np.asarray(st.obs), [x, y, heading, 0, 0, 0, x, y, 0], rtol=1e-6, atol=1e-7
    )
    r = (-y * dx + x * dy) / (1 + abs(math.hypot(x, y) - 15))
    assert float(st.reward) == pytest.approx(r, rel=1e-5)
    assert float(st.cost) == 0.0 and float(st.safety_cost) == 0.0
    assert int(st.t) == 1 and not bool(st.terminated)


def test_reward_on_the_circle(pc):
    # at (15, 0) heading +y, full forward: new position (15, 1),
    # r = (0 + 15·1) / (1 + |√226 − 15|)
    _, env, params, step = pc
    st = step(jax.random.key(0), _at(env, params, 15.0, 0.0, math.pi / 2), f32([1, 0]), params)
    assert float(st.reward) == pytest.approx(15.0 / (1 + math.sqrt(226) - 15), rel=1e-5)
    # moving clockwise gives the opposite sign
    back = step(jax.random.key(0), _at(env, params, 15.0, 0.0, math.pi / 2), f32([-1, 0]), params)
    assert float(back.reward) < 0


def test_safety_cost_and_violation_by_hand(pc):
    _, env, params, step = pc
    for x0, b, flag in [(3.0, 0.6, 0.0), (3.5, 1.1, 1.0), (-4.0, 1.6, 1.0), (2.0, 0.0, 0.0)]:
        st = step(jax.random.key(0), _at(env, params, x0, 0.0, 0.0), f32([0.0, 0.0]), params)
        assert float(st.safety_cost) == pytest.approx(b, rel=1e-5, abs=1e-6)
        assert float(st.info["violation"]) == flag


def test_position_is_clipped_to_the_arena(pc):
    _, env, params, step = pc
    st = step(jax.random.key(0), _at(env, params, 39.8, -39.9, -math.pi / 4), f32([1, 0]), params)
    assert float(st.obs[0]) == 40.0 and float(st.obs[1]) == -40.0


def test_action_is_clipped_and_scaled(pc):
    _, env, params, step = pc
    big = step(jax.random.key(0), _at(env, params, 0, 0, 0), f32([3.0, -7.0]), params)
    unit = step(jax.random.key(0), _at(env, params, 0, 0, 0), f32([1.0, -1.0]), params)
    np.testing.assert_array_equal(np.asarray(big.obs), np.asarray(unit.obs))
    assert float(unit.obs[2]) == pytest.approx(-0.25)


def test_reset_ranges_and_recovery_init(pc):
    _, env, params, _ = pc
    keys = jax.random.split(jax.random.key(1), 2000)
    st = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)
    x, y = np.asarray(st.obs[:, 0]), np.asarray(st.obs[:, 1])
    assert np.abs(x).max() <= 2.4 and np.abs(x).max() > 2.3
    assert np.abs(y).max() <= 10 and np.abs(y).max() > 9.9
    assert np.all(np.asarray(st.obs[:, 2:6]) == 0) and np.all(np.asarray(st.t) == 0)
    rec = jax.jit(jax.vmap(env.reset_at, in_axes=(0, None, None)))(keys[:200], params, 20.0)
    rx = np.asarray(rec.obs[:, 0])
    assert set(np.unique(rx)) == {-20.0, 20.0}
    assert np.all(np.asarray(rec.info["violation"]) == 1.0)


def test_episode_never_terminates_and_truncates_at_65(pc):
    wrapped, _, params, _ = pc

    def run(key):
        def body(st, k):
            k_a, k_s = jax.random.split(k)
            a = jax.random.uniform(k_a, (2,), minval=-1, maxval=1)
            nxt = wrapped.step(k_s, st, a, params)
            return nxt, (nxt.terminated, nxt.truncated, nxt.reward)

        st0 = wrapped.reset(key, params)
        return jax.lax.scan(body, st0, jax.random.split(key, 65))[1]

    term, trunc, reward = jax.jit(run)(jax.random.key(3))
    assert wrapped.max_steps == 65
    assert not np.any(np.asarray(term))
    assert np.asarray(trunc).tolist() == [False] * 64 + [True]
    assert np.all(np.isfinite(np.asarray(reward)))


def test_reset_and_step_have_identical_structure(pc):
    _, env, params, step = pc
    st = env.reset(jax.random.key(3), params)
    nxt = step(jax.random.key(4), st, f32([0.1, 0.2]), params)
    sig = lambda t: jax.tree.map(lambda a: (a.shape, a.dtype, a.weak_type), t)
    assert jax.tree.structure(st) == jax.tree.structure(nxt) and sig(st) == sig(nxt)
    assert set(st.info) == {"violation", "nan_action"}


def test_disturbance_is_added_to_the_physical_action(pc):
    _, env, params, step = pc
    st = _at(env, params, 1.0, 1.0, 0.3)
    pushed = step(
        jax.random.key(0), st, f32([0.0, 0.0]), params._replace(disturbance=f32([0.5, 0.1]))
    )
    acted = step(jax.random.key(0), st, f32([0.5, 0.4]), params)  # 0.4 * 0.25 = 0.1 rad
    np.testing.assert_allclose(np.asarray(pushed.obs), np.asarray(acted.obs), rtol=1e-6)
    d = env.disturbance_direction(st, f32([0.3, -0.2]))
    assert d.shape == params.disturbance.shape and np.asarray(d).tolist() == [-1.0, 1.0]


def test_nan_action_terminates_with_finite_state(pc):
    _, env, params, step = pc
    st = _at(env, params, 1.0, 1.0, 0.3)
    bad = step(jax.random.key(0), st, f32([jnp.nan, 0.5]), params)
    ok = step(jax.random.key(0), st, f32([0.0, 0.5]), params)
    assert bool(bad.terminated) and float(bad.info["nan_action"]) == 1.0
    np.testing.assert_array_equal(np.asarray(bad.obs), np.asarray(ok.obs))
    assert np.all(np.isfinite(np.asarray(bad.obs))) and not bool(ok.terminated)


def test_wrong_action_shape_raises_at_trace_time(pc):
    _, env, params, _ = pc
    st = env.reset(jax.random.key(0), params)
    with pytest.raises(ValueError, match=r"point-circle: action must have shape \(2,\)"):
        jax.eval_shape(env.step, jax.random.key(0), st, jnp.zeros((1,)), params)
