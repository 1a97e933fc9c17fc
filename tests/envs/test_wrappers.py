"""Wrappers: TimeLimit, ActionRepeat (sums all three signals), impulse and periodic disturbances.

Every wrapper is compared with a manual loop over the raw env's ``step`` (the disturbances with
``params.disturbance`` set by hand, notes §3).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.wrappers import (
    ActionRepeat,
    ImpulseDisturbance,
    PeriodicDisturbance,
    TimeLimit,
)

KEY = jax.random.key(0)


@pytest.fixture(scope="module")
def cartpole():
    """cartpole-safe (it has a safety cost) without actuation noise, raw (no TimeLimit)."""
    env, params = envs_jax.make("cartpole-safe", force_noise=0.0)
    return env.unwrapped, params


@pytest.fixture(scope="module")
def raw_step(cartpole):
    """The raw env's jitted step (the manual reference), compiled once."""
    return jax.jit(cartpole[0].step)


def assert_states_equal(a, b, **tol):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), **tol)


def test_time_limit_truncates_exactly_at_max_steps(cartpole):
    env, params = cartpole
    limited = TimeLimit(env, 3)
    step = jax.jit(limited.step)
    st = limited.reset(KEY, params)
    flags = []
    for _ in range(3):
        st = step(KEY, st, jnp.zeros(1), params)
        flags.append(bool(st.truncated))
    assert flags == [False, False, True]
    assert limited.unwrapped is env and limited.name == env.name  # attributes forwarded


def test_time_limit_does_not_truncate_a_terminal_step(cartpole):
    env, params = cartpole
    limited = TimeLimit(env, 1)
    st = env.reset(KEY, params)
    outside = st._replace(sim=st.sim.at[0].set(10.5))  # beyond x_threshold = 10: terminal
    nxt = jax.jit(limited.step)(KEY, outside, jnp.zeros(1), params)
    assert bool(nxt.terminated) and not bool(nxt.truncated)


@pytest.mark.parametrize("max_steps", [0, -5])
def test_time_limit_rejects_non_positive_limits(cartpole, max_steps):
    with pytest.raises(ValueError, match="max_steps must be > 0"):
        TimeLimit(cartpole[0], max_steps)


def manual_repeat(step, params, key, state, action, repeat):
    total = np.zeros(3)
    for k in jax.random.split(key, repeat):
        state = step(k, state, action, params)
        total += [float(state.reward), float(state.cost), float(state.safety_cost)]
        if bool(state.terminated | state.truncated):
            break
    return state, total


@pytest.mark.parametrize("x0, action", [(3.5, 0.3), (9.95, 1.0)])
def test_action_repeat_sums_reward_cost_and_safety_cost(cartpole, raw_step, x0, action):
    """x0 = 3.5: inside the safety margin (b > 0); x0 = 9.95: terminates mid-repeat."""
    env, params = cartpole
    repeat = 12
    start = env.reset_at(KEY, params, x0)
    a = jnp.array([action])
    got = jax.jit(ActionRepeat(env, repeat).step)(KEY, start, a, params)
    want, total = manual_repeat(raw_step, params, KEY, start, a, repeat)
    np.testing.assert_allclose([got.reward, got.cost, got.safety_cost], total, rtol=1e-5)
    assert total[2] > 0  # the safety cost really was summed
    assert_states_equal(got.obs, want.obs, rtol=1e-5, atol=1e-6)
    assert int(got.t) == int(want.t) and bool(got.terminated) == bool(want.terminated)
    if x0 > 9:
        assert bool(got.terminated) and int(got.t) < repeat  # stopped where the episode ended


def test_action_repeat_rejects_zero(cartpole):
    with pytest.raises(ValueError, match="repeat must be >= 1"):
        ActionRepeat(cartpole[0], 0)


def test_impulse_disturbance_acts_at_exactly_one_step_with_the_sign_of_x(cartpole, raw_step):
    env, params = cartpole
    magnitude, at_step = 80.0, 2
    wrapped = ImpulseDisturbance(env, magnitude, at_step)
    step = jax.jit(wrapped.step)
    manual = raw_step
    st = env.reset_at(KEY, params, 2.0)  # x > 0: the impulse pushes further right (+80 N)
    for t in range(5):
        a = jnp.array([0.1])
        got = step(KEY, st, a, params)
        force = magnitude * np.sign(float(st.sim[0])) if t == at_step else 0.0
        want = manual(KEY, st, a, params._replace(disturbance=jnp.float32(force)))
        assert_states_equal(got, want, rtol=1e-6, atol=1e-7)
        if t == at_step:
            assert force == magnitude
            plain = manual(KEY, st, a, params)
            assert float(got.sim[1]) > float(plain.sim[1])  # faster to the right
        st = got


def test_impulse_disturbance_opposes_the_action_on_the_quadrotor():
    env, params = envs_jax.make("quadrotor-cost")
    env = env.unwrapped
    st = env.reset(KEY, params)
    a = jnp.array([0.5, -0.5, 0.2, 0.0, 0.3, -0.1])
    got = jax.jit(ImpulseDisturbance(env, 0.02, 0).step)(KEY, st, a, params)
    d = 0.02 * -jnp.sign(a)  # -sign(a), and sign(0) = 0
    want = jax.jit(env.step)(KEY, st, a, params._replace(disturbance=d))
    assert_states_equal(got, want, rtol=1e-6, atol=1e-7)


def test_periodic_disturbance_is_a_sine_of_the_step_index(cartpole, raw_step):
    env, params = cartpole
    magnitude, period, phase = 30.0, 5.0, 0.4
    step = jax.jit(PeriodicDisturbance(env, magnitude, period, phase).step)
    st = env.reset_at(KEY, params, 1.0)
    for t in range(6):
        a = jnp.array([-0.2])
        got = step(KEY, st, a, params)
        force = magnitude * np.sin(2 * np.pi * t / period + phase)
        want = raw_step(KEY, st, a, params._replace(disturbance=jnp.float32(force)))
        assert_states_equal(got, want, rtol=1e-5, atol=1e-6)
        st = got
    with pytest.raises(ValueError, match="period must be > 0"):
        PeriodicDisturbance(env, 1.0, 0.0)
