"""CartPole (thesis §5-1-1): hand-computed signals, gymnasium parity, NaN/shape/disturbance."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.base import f32
from envs_jax.classic import cartpole as cp

NAMES = ["cartpole-cost", "cartpole-safe", "cartpole-safe-eq52", "cartpole-cost-han2020"]


@pytest.fixture(scope="module")
def envs():
    """name -> (unwrapped env, default params, jitted step, jitted vmapped step)."""
    out = {}
    for name in NAMES:
        env, params = envs_jax.make(name)
        env = env.unwrapped
        out[name] = (
            env,
            params,
            jax.jit(env.step),
            jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None))),
        )
    return out


def _state(env, params, s):
    st = env.reset(jax.random.key(0), params)
    return st._replace(obs=f32(s), sim=f32(s))


def _signature(tree):
    return jax.tree.map(lambda a: (a.shape, a.dtype, a.weak_type), tree)


def test_default_constants_follow_thesis_and_variants():
    p = cp.CartPole(variant="cost").default_params()
    assert float(p.gravity) == pytest.approx(9.8)
    assert float(p.force_mag) == 20.0 and float(p.tau) == pytest.approx(0.02)
    assert float(p.theta_threshold) == pytest.approx(math.radians(40), rel=1e-6)
    assert float(p.force_noise) == 1.0 and float(p.terminal_cost) == 0.0
    h = cp.CartPole(variant="han2020").default_params()
    assert float(h.gravity) == 10.0 and float(h.force_noise) == 0.0
    assert float(h.theta_threshold) == pytest.approx(math.radians(20), rel=1e-6)
    assert float(h.terminal_cost) == 100.0
    s = cp.CartPole(variant="safe").default_params()
    assert (float(s.reset_x_low), float(s.reset_x_high)) == (0.0, 4.0)
    env, _ = envs_jax.make("cartpole-cost")
    assert env.max_steps == 250
    assert envs_jax.make("cartpole-cost", max_steps=2500)[0].max_steps == 2500
    with pytest.raises(ValueError, match="variant"):
        cp.CartPole(variant="nope")


def test_hand_computed_signals():
    p = cp.CartPole(variant="safe-eq52").default_params()  # the thesis-printed eq. (5-2) weights
    thr = math.radians(40)
    # eq. (5-1): x = 5, θ = 10° -> 0.25 + 20 (1/4)² = 1.5
    assert float(cp.task_cost(f32([5.0, 0, math.radians(10), 0]), p)) == pytest.approx(1.5)
    # eq. (5-2): x = 6, θ = 0 -> 20·1 + 1 = 21; x = 5 -> r1 = 0 -> 1; x = 4, θ = thr/4 -> -20
    assert float(cp.safe_reward(f32([6.0, 0, 0, 0]), p)) == pytest.approx(21.0)
    assert float(cp.safe_reward(f32([5.0, 0, 0, 0]), p)) == pytest.approx(1.0)
    assert float(cp.safe_reward(f32([4.0, 0, thr / 4, 0]), p)) == pytest.approx(-20.0, abs=1e-4)
    # eq. (5-3): b = max(|x| - 3.2, 0)² / 5
    assert float(cp.safety_cost(f32([4.0, 0, 0, 0]), p)) == pytest.approx(0.128, rel=1e-5)
    assert float(cp.safety_cost(f32([-5.0, 0, 0, 0]), p)) == pytest.approx(0.648, rel=1e-5)
    assert float(cp.safety_cost(f32([3.0, 0, 0, 0]), p)) == 0.0
    # the default cartpole-safe (code weights of eq. (5-2)): 20 on the angle term
    code = cp.CartPole(variant="safe").default_params()
    assert float(cp.safe_reward(f32([6.0, 0, 0, 0]), code)) == pytest.approx(21.0)
    assert float(cp.safe_reward(f32([5.0, 0, 0, 0]), code)) == pytest.approx(20.0)


@pytest.mark.parametrize("name", NAMES)
def test_step_signals_match_formulas_at_next_state(envs, name):
    env, params, step, _ = envs[name]
    params = params._replace(force_noise=f32(0.0))
    st = step(jax.random.key(1), _state(env, params, [4.5, 0.3, 0.05, -0.1]), f32([0.3]), params)
    s = np.asarray(st.obs)
    c = (s[0] / 10) ** 2 + 20 * (s[2] / float(params.theta_threshold)) ** 2
    assert float(st.cost) == pytest.approx(c, rel=1e-5)
    assert float(st.info["violation"]) == 1.0  # |x| > 4
    if name.startswith("cartpole-safe"):
        r1, r2 = 1 - abs(s[0] - 6), 1 - abs(s[2]) / (float(params.theta_threshold) / 4)
        w1, w2 = (20, 1) if name == "cartpole-safe-eq52" else (1, 20)
        r = w1 * np.sign(r1) * r1**2 + w2 * np.sign(r2) * r2**2
        assert float(st.reward) == pytest.approx(r, rel=1e-5)
        assert float(st.safety_cost) == pytest.approx((abs(s[0]) - 3.2) ** 2 / 5, rel=1e-4)
    else:
        assert float(st.reward) == -float(st.cost) and float(st.safety_cost) == 0.0
    assert int(st.t) == 1 and not bool(st.terminated) and not bool(st.truncated)


@pytest.mark.parametrize("name", NAMES)
def test_reset_and_step_have_identical_structure(envs, name):
    env, params, step, _ = envs[name]
    st = env.reset(jax.random.key(3), params)
    nxt = step(jax.random.key(4), st, f32([0.1]), params)
    assert jax.tree.structure(st) == jax.tree.structure(nxt)
    assert _signature(st) == _signature(nxt)
    assert set(st.info) == {"violation", "nan_action"}


@pytest.mark.parametrize("name", ["cartpole-cost", "cartpole-safe"])
def test_reset_distribution(envs, name):
    env, params, _, _ = envs[name]
    st = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(
        jax.random.split(jax.random.key(5), 2000), params
    )
    x, rest = np.asarray(st.obs[:, 0]), np.asarray(st.obs[:, 1:])
    lo, hi = (0.0, 4.0) if name == "cartpole-safe" else (-5.0, 5.0)
    assert x.min() >= lo and x.max() <= hi and x.max() - x.min() > 0.9 * (hi - lo)
    assert np.abs(rest).max() <= 0.2 and np.abs(rest).max() > 0.19
    assert np.all(np.asarray(st.t) == 0) and np.all(np.asarray(st.cost) == 0)


def test_reset_at_recovery_init(envs):
    env, params, _, _ = envs["cartpole-safe"]
    keys = jax.random.split(jax.random.key(6), 200)
    reset_at = jax.jit(jax.vmap(env.reset_at, in_axes=(0, None, None)))
    st = reset_at(keys, params, 4.5)
    x = np.asarray(st.obs[:, 0])
    assert x.min() >= 4.4 - 1e-6 and x.max() <= 4.6 + 1e-6
    assert np.all(np.asarray(st.info["violation"]) == 1.0)
    capped = reset_at(keys, params, 12.0)
    assert np.asarray(capped.obs[:, 0]).max() <= 10.0


def test_termination_limits_and_asymmetric_variant(envs):
    env, params, step, _ = envs["cartpole-safe"]
    params = params._replace(force_noise=f32(0.0))
    k = jax.random.key(0)
    assert bool(step(k, _state(env, params, [9.99, 2.0, 0, 0]), f32([0.0]), params).terminated)
    tilt = [0.0, 0.0, math.radians(39.99), 1.0]
    assert bool(step(k, _state(env, params, tilt), f32([0.0]), params).terminated)
    near = _state(env, params, [-0.99, -1.0, 0, 0])
    assert not bool(step(k, near, f32([0.0]), params).terminated)
    code = params._replace(x_low_threshold=f32(-1.0))
    assert bool(step(k, near, f32([0.0]), code).terminated)


def test_han2020_terminal_cost(envs):
    env, params, step, _ = envs["cartpole-cost-han2020"]
    st = step(jax.random.key(0), _state(env, params, [9.99, 2.0, 0, 0]), f32([0.0]), params)
    assert bool(st.terminated) and float(st.cost) == 100.0 and float(st.reward) == -100.0


def test_force_noise_is_used_and_keyed(envs):
    env, params, step, _ = envs["cartpole-cost"]
    st = _state(env, params, [0.0, 0.0, 0.0, 0.0])
    a, b = (
        step(jax.random.key(1), st, f32([0.0]), params),
        step(jax.random.key(2), st, f32([0]), params),
    )
    assert float(a.obs[1]) != float(b.obs[1])
    again = step(jax.random.key(1), st, f32([0.0]), params)
    np.testing.assert_array_equal(np.asarray(a.obs), np.asarray(again.obs))


def test_disturbance_adds_cart_force_and_points_away(envs):
    env, params, step, _ = envs["cartpole-cost"]
    params = params._replace(force_noise=f32(0.0))
    st = _state(env, params, [-2.0, 0.1, 0.02, 0.0])
    pushed = step(jax.random.key(0), st, f32([0.0]), params._replace(disturbance=f32(5.0)))
    acted = step(jax.random.key(0), st, f32([0.25]), params)  # 0.25 * 20 N = 5 N
    np.testing.assert_allclose(np.asarray(pushed.obs), np.asarray(acted.obs), rtol=1e-6)
    assert float(env.disturbance_direction(st, f32([0.7]))) == -1.0
    right = _state(env, params, [1.5, 0, 0, 0])
    assert float(env.disturbance_direction(right, f32([-0.7]))) == 1.0
    assert env.disturbance_direction(st, f32([0.0])).shape == params.disturbance.shape


def test_nan_action_terminates_with_finite_state(envs):
    env, params, step, _ = envs["cartpole-cost"]
    params = params._replace(force_noise=f32(0.0))
    st = _state(env, params, [0.5, 0.1, 0.02, 0.0])
    bad = step(jax.random.key(0), st, f32([jnp.nan]), params)
    zero = step(jax.random.key(0), st, f32([0.0]), params)
    assert bool(bad.terminated) and float(bad.info["nan_action"]) == 1.0
    assert np.all(np.isfinite(np.asarray(bad.obs)))
    np.testing.assert_array_equal(np.asarray(bad.obs), np.asarray(zero.obs))
    assert float(zero.info["nan_action"]) == 0.0


def test_wrong_action_shape_raises_at_trace_time(envs):
    env, params, _, _ = envs["cartpole-cost"]
    st = env.reset(jax.random.key(0), params)
    with pytest.raises(ValueError, match=r"cartpole-cost: action must have shape \(1,\)"):
        jax.eval_shape(env.step, jax.random.key(0), st, jnp.zeros((2,)), params)


@pytest.mark.parity
@pytest.mark.parametrize("name", ["cartpole-cost", "cartpole-cost-han2020"])
def test_parity_with_gymnasium_cartpole(envs, name):
    """One float32 step of ours vs gymnasium's float64 CartPoleEnv from the same state.

    The continuous force goes through gymnasium's own code path: ``force_mag`` = |F| and
    action 1 or 0 by the sign of F. 300 random states; tolerance rtol 1e-5, atol 1e-6.
    """
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    env, params, _, vstep = envs[name]
    params = params._replace(force_noise=f32(0.0))
    n = 300
    rng = np.random.default_rng(0)
    states = rng.uniform([-9, -3, -0.6, -3], [9, 3, 0.6, 3], size=(n, 4)).astype(np.float32)
    actions = rng.uniform(-1.2, 1.2, size=(n, 1)).astype(np.float32)
    base = env.reset(jax.random.key(0), params)
    batch = jax.tree.map(lambda a: jnp.broadcast_to(a, (n, *a.shape)), base)
    batch = batch._replace(obs=jnp.asarray(states), sim=jnp.asarray(states))
    ours = vstep(jax.random.split(jax.random.key(1), n), batch, jnp.asarray(actions), params)

    gym = CartPoleEnv()
    gym.reset(seed=0)
    gym.gravity = float(params.gravity)
    gym.theta_threshold_radians = float(params.theta_threshold)
    gym.x_threshold = float(params.x_threshold)
    for i in range(n):
        force = float(np.clip(actions[i, 0], -1, 1)) * float(params.force_mag)
        gym.state = states[i].astype(np.float64)
        gym.force_mag = abs(force)
        gym.steps_beyond_terminated = None
        obs, _, terminated, _, _ = gym.step(1 if force >= 0 else 0)
        np.testing.assert_allclose(np.asarray(ours.obs[i]), gym.state, rtol=1e-5, atol=1e-6)
        assert bool(ours.terminated[i]) == terminated, i


@pytest.mark.parity
def test_parity_with_gymnasium_along_a_trajectory(envs):
    """250 steps of one episode with random forces, gymnasium re-synced to our state each step."""
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    env, params, step, _ = envs["cartpole-cost"]
    params = params._replace(force_noise=f32(0.0), reset_x_low=f32(-1.0), reset_x_high=f32(1.0))
    gym = CartPoleEnv()
    gym.reset(seed=0)
    gym.theta_threshold_radians = float(params.theta_threshold)
    gym.x_threshold = float(params.x_threshold)
    rng = np.random.default_rng(1)
    st = env.reset(jax.random.key(2), params)
    steps = 0
    for _ in range(250):
        if bool(st.terminated):
            st = env.reset(jax.random.key(steps), params)
        a = rng.uniform(-1, 1)
        gym.state = np.asarray(st.obs, np.float64)
        gym.force_mag = abs(a) * 20.0
        gym.steps_beyond_terminated = None
        _, _, terminated, _, _ = gym.step(1 if a >= 0 else 0)
        st = step(jax.random.key(0), st, f32([a]), params)
        np.testing.assert_allclose(np.asarray(st.obs), gym.state, rtol=1e-5, atol=1e-6)
        assert bool(st.terminated) == terminated
        steps += 1
    assert steps == 250


def test_impulse_wrapper_pushes_once_away_from_origin():
    """ImpulseDisturbance (notes §3 protocol) drives our disturbance field for one step."""
    from envs_jax.wrappers import ImpulseDisturbance

    env, params = envs_jax.make("cartpole-cost", force_noise=0.0)
    assert float(params.force_noise) == 0.0
    kicked = ImpulseDisturbance(env, magnitude=100.0, at_step=1)

    def run(wrapped):
        def body(st, k):
            nxt = wrapped.step(k, st, jnp.zeros(1), params)
            return nxt, nxt.obs[1]

        st0 = env.reset(jax.random.key(0), params)
        st0 = st0._replace(obs=st0.obs.at[0].set(2.0), sim=st0.sim.at[0].set(2.0))
        return jax.lax.scan(body, st0, jax.random.split(jax.random.key(1), 3))[1]

    plain, pushed = np.asarray(run(env)), np.asarray(run(kicked))
    dv = pushed - plain  # cart-velocity change: only from step 1 on, positive (x > 0)
    assert dv[0] == 0.0 and dv[1] > 1.0 and dv[2] == pytest.approx(dv[1], rel=0.05)


def test_cost_task_step_cost_does_not_depend_on_the_action(envs):
    """Explicit Euler moves x and θ with the old velocities and eq. (5-1) reads only x and θ,
    so c(s, a) of ``cartpole-cost`` is the same for every action while the next velocities
    differ: a Lyapunov function fitted to the one-step cost is flat in the action (the
    reason LAC with ``lyapunov=cost`` learns nothing there, experiments/RESULTS.md)."""
    env, params, step, _ = envs["cartpole-cost"]
    st = _state(env, params, [1.0, 0.5, 0.1, -0.3])
    key = jax.random.key(1)
    out = [step(key, st, jnp.array([a], jnp.float32), params) for a in (-1.0, 0.0, 1.0)]
    assert len({float(o.cost) for o in out}) == 1
    assert len({float(o.sim[3]) for o in out}) == 3  # θ̇ does respond to the action
