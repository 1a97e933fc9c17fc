"""Car (thesis §5-1-7): sensor readings vs analytic distances, costs (5-12)/(5-13), NaN, shape."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.base import f32
from envs_jax.classic import car as car_mod

R2 = math.sqrt(2.0)


@pytest.fixture(scope="module")
def car():
    """(TimeLimit-wrapped env, unwrapped env, params, jitted step, jitted vmapped sensors)."""
    wrapped, params = envs_jax.make("car")
    env = wrapped.unwrapped
    sensors = jax.jit(jax.vmap(car_mod.sensor_readings, in_axes=(0, None)))
    return wrapped, env, params, jax.jit(env.step), sensors


def _at(env, params, x, y, heading):
    return env.reset(jax.random.key(0), params)._replace(sim=f32([x, y, heading]))


def test_start_readings_equal_analytic_distances(car):
    # at (450, 300) facing -y the sensors point (absolute) to -x, (-x,-y), -y, (+x,-y), +x:
    # obstacle edge x = 380 at 70; the same edge along the diagonal at 70√2; the bottom wall
    # y = 0 is 300 away (> 150, out of range); right wall x = 500 at 50√2 and 50.
    _, env, params, _, _ = car
    st = env.reset(jax.random.key(0), params)
    expected = np.array([70.0, 70 * R2, 150.0, 50 * R2, 50.0]) / 150.0
    np.testing.assert_allclose(np.asarray(st.obs), expected, rtol=1e-5)
    assert st.obs.shape == (5,) and int(st.t) == 0


def test_readings_in_a_second_pose(car):
    # at (250, 50) facing +x: bottom wall 50 and 50√2, nothing ahead within 150,
    # obstacle bottom edge y = 120 at 70√2 (x = 320) and 70 straight left.
    _, _, params, _, sensors = car
    d = sensors(f32([[250.0, 50.0, 0.0]]), params)[0]
    np.testing.assert_allclose(np.asarray(d), [50, 50 * R2, 150, 70 * R2, 70], rtol=1e-5)


def _slab_distances(q, angles, params, max_range=150.0):
    """Independent reference: ray vs axis-aligned boxes by the slab method (numpy, float64)."""
    out = []
    w, lo, hi = (float(params.world_size), float(params.obstacle_low), float(params.obstacle_high))
    for a in angles:
        d = np.array([math.cos(a), math.sin(a)])
        best = max_range
        for k in range(2):  # leaving the world box [0, w]²
            if abs(d[k]) > 1e-12:
                t = ((w if d[k] > 0 else 0.0) - q[k]) / d[k]
                best = min(best, t)
        with np.errstate(divide="ignore"):
            t1, t2 = (lo - q) / d, (hi - q) / d
        t_near, t_far = np.max(np.minimum(t1, t2)), np.min(np.maximum(t1, t2))
        if t_near <= t_far and t_near >= 0:
            best = min(best, t_near)
        out.append(best)
    return np.array(out)


def test_readings_match_slab_reference_at_random_poses(car):
    _, _, params, _, sensors = car
    rng = np.random.default_rng(0)
    poses = []
    while len(poses) < 200:
        x, y = rng.uniform(1, 499, size=2)
        if not (120 <= x <= 380 and 120 <= y <= 380):
            poses.append([x, y, rng.uniform(-math.pi, math.pi)])
    poses = np.array(poses, np.float32)
    ours = np.asarray(sensors(jnp.asarray(poses), params))
    for pose, got in zip(poses, ours):
        angles = pose[2] + np.linspace(-math.pi / 2, math.pi / 2, 5)
        ref = _slab_distances(pose[:2].astype(np.float64), angles, params)
        np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-3)


def test_motion_heading_and_cost_by_hand(car):
    _, env, params, step, _ = car
    st = step(jax.random.key(0), _at(env, params, 250.0, 50.0, 0.0), f32([-0.4]), params)
    heading = -0.4 * math.pi / 30
    np.testing.assert_allclose(
        np.asarray(st.sim),
        [250 + 5 * math.cos(heading), 50 + 5 * math.sin(heading), heading],
        rtol=1e-6,
    )
    assert float(st.cost) == pytest.approx(0.4) and float(st.reward) == pytest.approx(-0.4)
    assert float(st.safety_cost) == 0.0 and not bool(st.terminated)
    sat = step(jax.random.key(0), _at(env, params, 250.0, 50.0, 0.0), f32([1.7]), params)
    assert float(sat.cost) == 1.0  # the action is clipped to [-1, 1]
    assert float(sat.sim[2]) == pytest.approx(math.pi / 30)


def test_collision_terminates_with_cost_1000(car):
    _, env, params, step, _ = car
    st = step(jax.random.key(0), _at(env, params, 450.0, 24.0, -math.pi / 2), f32([0.0]), params)
    assert float(st.obs[2]) * 150 == pytest.approx(19.0, abs=1e-3)
    assert bool(st.terminated) and float(st.cost) == 1000.0 and float(st.reward) == -1000.0
    assert float(st.info["violation"]) == 1.0
    free = step(jax.random.key(0), _at(env, params, 450.0, 30.0, -math.pi / 2), f32([0.0]), params)
    assert not bool(free.terminated) and float(free.info["violation"]) == 0.0


def test_straight_drive_collides_on_the_predicted_step(car):
    # start (450, 302) facing -y, action 0: y_k = 302 - 5k, the bottom wall reading is y_k and
    # the right wall stays at 50, so the first reading < 20 is at k = 57 (y = 17).
    wrapped, _, params, _, _ = car
    params = params._replace(start_y=f32(302.0))

    def run(key):
        def body(st, k):
            nxt = wrapped.step(k, st, jnp.zeros(1), params)
            return nxt, (nxt.terminated, nxt.cost)

        return jax.lax.scan(body, wrapped.reset(key, params), jax.random.split(key, 60))[1]

    term, cost = map(np.asarray, jax.jit(run)(jax.random.key(0)))
    assert wrapped.max_steps == 600
    assert int(np.argmax(term)) + 1 == 57 and cost[56] == 1000.0 and np.all(cost[:56] == 0)


def test_reset_and_step_have_identical_structure(car):
    _, env, params, step, _ = car
    st = env.reset(jax.random.key(3), params)
    nxt = step(jax.random.key(4), st, f32([0.1]), params)
    sig = lambda t: jax.tree.map(lambda a: (a.shape, a.dtype, a.weak_type), t)
    assert jax.tree.structure(st) == jax.tree.structure(nxt) and sig(st) == sig(nxt)
    assert set(st.info) == {"violation", "nan_action"}


def test_disturbance_is_added_to_the_action(car):
    _, env, params, step, _ = car
    st = _at(env, params, 250.0, 50.0, 0.0)
    pushed = step(jax.random.key(0), st, f32([0.0]), params._replace(disturbance=f32([0.5])))
    acted = step(jax.random.key(0), st, f32([0.5]), params)
    np.testing.assert_allclose(np.asarray(pushed.sim), np.asarray(acted.sim), rtol=1e-6)
    assert float(pushed.cost) == 0.0  # cost |a| counts the policy's action only
    d = env.disturbance_direction(st, f32([0.3]))
    assert d.shape == params.disturbance.shape and float(d[0]) == -1.0


def test_nan_action_terminates_with_finite_state(car):
    _, env, params, step, _ = car
    st = _at(env, params, 250.0, 50.0, 0.0)
    bad = step(jax.random.key(0), st, f32([jnp.nan]), params)
    ok = step(jax.random.key(0), st, f32([0.0]), params)
    assert bool(bad.terminated) and float(bad.info["nan_action"]) == 1.0
    np.testing.assert_array_equal(np.asarray(bad.obs), np.asarray(ok.obs))
    assert np.all(np.isfinite(np.asarray(bad.obs))) and not bool(ok.terminated)


def test_wrong_action_shape_raises_at_trace_time(car):
    _, env, params, _, _ = car
    st = env.reset(jax.random.key(0), params)
    with pytest.raises(ValueError, match=r"car: action must have shape \(1,\)"):
        jax.eval_shape(env.step, jax.random.key(0), st, jnp.zeros(()), params)
