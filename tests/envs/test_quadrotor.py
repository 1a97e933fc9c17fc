"""Quadrotor (thesis §5-1-8): inner PD hover, rotor limits, hand-computed signals, tracking.

The PD controller and equations of motion follow yrlu/quadrotor; these tests check them by
behaviour (hover from a tilted start, a hand-written tracking policy following the helix) and
check every signal against numbers computed by hand from thesis eqs. 5-14..5-16.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.classic import quadrotor as quad

KEY = jax.random.key(0)


@pytest.fixture(scope="module")
def envs():
    return quad.QuadrotorEnv(safe=False), quad.QuadrotorEnv(safe=True)


@pytest.fixture(scope="module")
def step(envs):
    return jax.jit(envs[1].step)


def static_target_params():
    """A reference that never moves: the helix sweeps 0 rad and rises 0 m."""
    return quad.default_params()._replace(helix_angle=jnp.float32(0), helix_height=jnp.float32(0))


def tracking_policy(state, params):
    """Feed-forward + PD on the reference, mapped onto the (dp, dv) offsets (test-only)."""
    x, h = state.sim, params.dt
    t = state.t.astype(jnp.float32) * h
    r0, r1, r2 = (quad.reference(t + k * h, params) for k in range(3))
    ref_vel, ref_acc = (r2 - r0) / (2 * h), (r2 - 2 * r1 + r0) / h**2
    acc = ref_acc + 6.0 * (ref_vel - x[3:6]) + 9.0 * (r1 - x[0:3])
    # the inner PD turns (dp, dv) into acc = Kp dp + Kd dv; split acc equally between them
    g = acc / (params.kp + params.kd)
    return jnp.clip(
        jnp.concatenate([g / params.action_high[:3], g / params.action_high[3:]]), -1, 1
    )


@pytest.fixture(scope="module")
def run_policy(envs):
    """(terminated, tracking error, sim state, cost) per step of the hand tracker, or of
    the zero action, over 2000 steps of quadrotor-safe (``cost_task``: quadrotor-cost)."""

    def run(params, zero_action, cost_task=False):
        env = envs[0] if cost_task else envs[1]

        def body(st, _):
            a = tracking_policy(st, params) * (1.0 - zero_action)
            nxt = env.step(KEY, st, a, params)
            return nxt, (nxt.terminated, nxt.info["tracking_error"], nxt.sim, nxt.cost)

        return jax.lax.scan(body, env.reset(KEY, params), None, length=2000)[1]

    return jax.jit(run, static_argnames="cost_task")


def first_termination(terminated):
    terminated = np.asarray(terminated)
    return int(np.argmax(terminated)) + 1 if terminated.any() else None


def test_reference_helix_profile():
    p = quad.default_params()
    np.testing.assert_allclose(quad.reference(jnp.float32(0.0), p), [5.0, 0.0, 0.0], atol=1e-6)
    # half time: s = 1/2 -> angle pi, z = 1.25
    np.testing.assert_allclose(quad.reference(jnp.float32(6.0), p), [-5.0, 0.0, 1.25], atol=1e-5)
    # trapezoid: s(3 s) = 2 (1/4)^2 = 1/8 -> angle pi/4
    want = [5 * np.cos(np.pi / 4), 5 * np.sin(np.pi / 4), 2.5 / 8]
    np.testing.assert_allclose(quad.reference(jnp.float32(3.0), p), want, atol=1e-5)
    for t in (12.0, 20.0):  # holds (5, 0, 2.5) after 12 s
        np.testing.assert_allclose(quad.reference(jnp.float32(t), p), [5, 0, 2.5], atol=1e-5)


def test_pd_controller_at_hover_gives_weight_and_no_moment():
    p = quad.default_params()
    x = quad.hover_state(jnp.array([1.0, 2.0, 3.0]))
    force, moment = quad.pd_controller(x, x[0:3], x[3:6], p)
    np.testing.assert_allclose(force, 0.030 * 9.81, rtol=1e-6)
    np.testing.assert_allclose(moment, 0.0, atol=1e-12)
    # hovering at rest: the state derivative is zero
    np.testing.assert_allclose(quad.dynamics(x, force, moment, p), 0.0, atol=1e-6)


def test_rotor_clamp_limits_total_thrust_and_moments():
    p = quad.default_params()
    weight = 0.030 * 9.81
    force, moment = quad.clamp_rotors(jnp.float32(10 * weight), jnp.zeros(3), p)
    np.testing.assert_allclose(force, 2.5 * weight, rtol=1e-6)  # four rotors at 2.5 mg/4
    force, _ = quad.clamp_rotors(jnp.float32(0.0), jnp.zeros(3), p)
    np.testing.assert_allclose(force, 0.05 * weight, rtol=1e-6)
    # hover thrust with a large roll moment: rotors 2/4 saturate at 2.5 mg/4 and 0.05 mg/4
    force, moment = quad.clamp_rotors(jnp.float32(weight), jnp.array([1.0, 0.0, 0.7]), p)
    want_mx = 0.046 * (2.5 - 0.05) * weight / 4
    np.testing.assert_allclose(moment, [want_mx, 0.0, 0.7], rtol=1e-5)
    np.testing.assert_allclose(force, weight / 2 + (2.5 + 0.05) * weight / 4, rtol=1e-5)


def test_hover_with_zero_action_from_rest_and_from_a_small_tilt(envs, step):
    env, p = envs[1], static_target_params()
    rest = env.reset(KEY, p)
    half = 0.01  # 0.02 rad roll plus body rates; zero action has no position feedback, so
    tilted = rest.sim.at[6:10].set(jnp.array([np.cos(half), np.sin(half), 0.0, 0.0]))
    tilted = rest._replace(sim=tilted.at[10:13].set(jnp.array([0.2, -0.2, 0.1])))
    for st in (rest, tilted):  # the velocity picked up while tilted persists (v_des = v)
        errors = []
        for _ in range(300):
            st = step(KEY, st, jnp.zeros(6), p)
            assert not bool(st.terminated)
            errors.append(float(st.info["tracking_error"]))
        assert max(errors) < 0.05
        np.testing.assert_allclose(st.sim[6:10], [1.0, 0.0, 0.0, 0.0], atol=1e-3)  # levelled
        np.testing.assert_allclose(st.sim[10:13], 0.0, atol=1e-3)


def test_pd_controller_returns_to_a_fixed_setpoint():
    """Closed loop of controller + rotor limits + EOM alone, setpoint = hover target."""
    p = quad.default_params()
    target = jnp.array([5.0, 0.0, 1.0])
    half = 0.1  # 0.2 rad pitch, 5 cm off in x and z
    x0 = quad.hover_state(target + jnp.array([0.05, 0.0, -0.05]))
    x0 = x0.at[6:10].set(jnp.array([np.cos(half), 0.0, np.sin(half), 0.0]))

    def body(x, _):
        force, moment = quad.pd_controller(x, target, jnp.zeros(3), p)
        x = x + p.dt * quad.dynamics(x, force, moment, p)
        return x, jnp.linalg.norm(x[0:3] - target)

    x, err = jax.jit(lambda x: jax.lax.scan(body, x, None, length=800))(x0)
    assert float(err[-1]) < 1e-3  # settled after 4 s
    assert float(jnp.max(err)) < 0.2
    np.testing.assert_allclose(x[3:6], 0.0, atol=1e-3)


def test_hand_policy_tracks_helix_while_feasible(run_policy):
    p = quad.default_params()
    zero_term, _, _, _ = run_policy(p, jnp.float32(1.0))
    term, err, _, _ = run_policy(p, jnp.float32(0.0))
    n_zero, n_track = first_termination(zero_term), first_termination(term)
    # zero action holds position while the helix moves away: ~0.1 m after ~0.5 s
    assert n_zero is not None and n_zero < 150
    # the bounded offsets give at most Kp 0.1 + Kd 0.1 = 2.7 m/s^2 per axis; the helix needs
    # R w^2 > 2.7 m/s^2 after ~4.2 s, so even a good policy ends before ~1000 steps
    assert n_track is not None and 700 <= n_track <= 1100
    # on a slower helix (40 s) the same policy tracks the whole episode within 1 cm
    term, err, sim, _ = run_policy(p._replace(helix_time=jnp.float32(40.0)), jnp.float32(0.0))
    assert first_termination(term) is None
    assert float(jnp.max(err)) < 0.01
    assert np.all(np.isfinite(np.asarray(sim)))


def test_cost_task_makes_ending_early_cheaper_than_tracking(run_policy):
    """quadrotor-cost sums d until the tracking fails, with nothing for ending: the zero
    action's short episode costs less than the hand tracker's long one, so a cost
    minimiser is not pushed to track (why LAC stays at the zero action's episode,
    experiments/RESULTS.md)."""
    p = quad.default_params()

    def length_and_cost(zero_action):
        terminated, _, _, cost = run_policy(p, jnp.float32(zero_action), cost_task=True)
        terminated, cost = np.asarray(terminated), np.asarray(cost)
        n = first_termination(terminated)
        return n, float(cost[:n].sum())

    n_zero, cost_zero = length_and_cost(1.0)
    n_track, cost_track = length_and_cost(0.0)
    assert n_zero < 150 and n_track > 5 * n_zero
    assert cost_zero > 0 and cost_track > 5 * cost_zero


def at_position(env, params, offset):
    st = env.reset(KEY, params)
    return st._replace(sim=quad.hover_state(st.sim[0:3] + jnp.asarray(offset, jnp.float32)))


def test_hand_computed_costs(envs):
    cost_env, safe_env = envs
    p = quad.default_params()
    # at rest 5 cm from the t=0 target; explicit Euler keeps p' = p (old velocity is 0)
    for env in envs:
        nxt = env.step(KEY, at_position(env, p, [0.03, 0.04, 0.0]), jnp.zeros(6), p)
        np.testing.assert_allclose(nxt.cost, 0.05, rtol=1e-4)
        assert not bool(nxt.terminated)
        np.testing.assert_allclose(nxt.info["tracking_error"], 0.05, rtol=1e-4)
    nxt = cost_env.step(KEY, at_position(cost_env, p, [0.03, 0.04, 0.0]), jnp.zeros(6), p)
    np.testing.assert_allclose(nxt.reward, -0.05, rtol=1e-4)  # eq. 5-14, reward = -cost
    assert float(nxt.safety_cost) == 0.0
    nxt = safe_env.step(KEY, at_position(safe_env, p, [0.03, 0.04, 0.0]), jnp.zeros(6), p)
    np.testing.assert_allclose(nxt.reward, 0.95, rtol=1e-5)  # eq. 5-15


@pytest.mark.parametrize(
    "z, thesis_b, thesis_viol, code_b, code_viol",
    [(0.2, 0.0, 0.0, 0.0, 0.0), (0.35, 0.0, 0.0, 35.0, 1.0), (0.45, 5.0, 0.0, 45.0, 1.0),
     (0.6, 20.0, 1.0, 60.0, 1.0)],
)  # fmt: skip
def test_safety_cost_on_z(envs, z, thesis_b, thesis_viol, code_b, code_viol):
    cost_env, safe_env = envs
    p = quad.default_params()
    state = at_position(safe_env, p, [0.0, 0.0, z])
    nxt = safe_env.step(KEY, state, jnp.zeros(6), p)  # eq. 5-16 with z: 100 max(z - 0.4, 0)
    np.testing.assert_allclose(nxt.safety_cost, thesis_b, atol=1e-3)
    assert float(nxt.info["violation"]) == thesis_viol
    np.testing.assert_allclose(nxt.cost, z, rtol=1e-4)
    nxt = safe_env.step(KEY, state, jnp.zeros(6), p._replace(code_safety_cost=jnp.float32(1)))
    np.testing.assert_allclose(nxt.safety_cost, code_b, rtol=1e-4)
    assert float(nxt.info["violation"]) == code_viol
    nxt = cost_env.step(KEY, state, jnp.zeros(6), p)
    assert float(nxt.safety_cost) == 0.0 and float(nxt.info["violation"]) == 0.0


def test_termination_pre_step_and_post_step_variants(envs):
    env, p = envs[1], quad.default_params()
    inside = env.step(KEY, at_position(env, p, [0.0, 0.09, 0.0]), jnp.zeros(6), p)
    outside = env.step(KEY, at_position(env, p, [0.0, 0.11, 0.0]), jnp.zeros(6), p)
    assert not bool(inside.terminated) and bool(outside.terminated)
    # post-step variant: a state drifting out within the step terminates on the new position
    st = at_position(env, p, [0.0, 0.09, 0.0])
    st = st._replace(sim=st.sim.at[4].set(5.0))  # 5 m/s in y: p' moves 2.5 cm
    pre = env.step(KEY, st, jnp.zeros(6), p)
    post = env.step(KEY, st, jnp.zeros(6), p._replace(pre_step_termination=jnp.float32(0)))
    assert not bool(pre.terminated) and bool(post.terminated)


def test_nan_action_terminates_and_keeps_state_finite(envs, step):
    env, p = envs[1], quad.default_params()
    nxt = step(KEY, env.reset(KEY, p), jnp.array([jnp.nan, 0, 0, 0, 0, 0]), p)
    assert bool(nxt.terminated) and float(nxt.info["nan_action"]) == 1.0
    assert np.all(np.isfinite(np.asarray(nxt.obs)))


def test_disturbance_is_added_to_the_physical_offset(envs):
    env, p = envs[1], quad.default_params()
    st = env.reset(KEY, p)
    a = jnp.array([0.5, -0.5, 0.25, 0.0, 0.2, -0.1])
    d = jnp.array([0.01, 0.02, -0.005, 0.03, 0.0, 0.01])
    disturbed = env.step(KEY, st, a, p._replace(disturbance=d))
    shifted = env.step(KEY, st, a + d / p.action_high, p)
    np.testing.assert_allclose(disturbed.obs, shifted.obs, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(env.disturbance_direction(st, a), -jnp.sign(a))


def test_bad_action_shape_raises(envs):
    env, p = envs[0], quad.default_params()
    with pytest.raises(ValueError, match=r"quadrotor-cost: action must have shape \(6,\)"):
        env.step(KEY, env.reset(KEY, p), jnp.zeros(4), p)
