"""pong / pong-safe: rules, rendering, preprocessing, eq. 5-10 by both routes, bad input.

The env contract and gymnasium's ``check_env`` run on both names through test_contract.py and
test_gymnasium_adapter.py; the comparison with the real game (ale_py) is test_pong_parity.py.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.pong import game as G
from envs_jax.pong import render as R
from envs_jax.pong.env import OBS_SHAPE, paddle_safety_cost, safety_cost_from_frame

#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``safe``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_pong")


@pytest.fixture(scope="module")
def safe():
    env, params = envs_jax.make("pong-safe")
    return env, params, jax.jit(env.reset), jax.jit(env.step)


def frame_scan(actions, params, start=None):
    """Frame-level rollout: (games [T], grey frames [T, 210, 160])."""

    def body(g, xs):
        key, a = xs
        g, r = G.frame_step(key, g, a, params)
        return g, (g, R.render_grey(g), r)

    g0 = G.initial_game(params.serve_delay) if start is None else start
    keys = jax.random.split(jax.random.key(0), len(actions))
    return jax.jit(lambda k, a: jax.lax.scan(body, g0, (k, a))[1])(keys, jnp.asarray(actions))


@pytest.fixture(scope="module")
def trace(safe):
    """300 frames: paddle pushed up, then down into the zone and held, then random."""
    _, params, _, _ = safe
    rng = np.random.default_rng(0)
    actions = np.r_[np.full(40, 2), np.full(120, 3), rng.integers(0, 6, 140)].astype(np.int32)
    games, greys, rewards = frame_scan(actions, params)
    return actions, games, np.asarray(greys), np.asarray(rewards)


def test_reset_observation_layout(safe):
    env, params, reset, _ = safe
    st = reset(jax.random.key(0), params)
    assert env.action_space.n == 6 and env.action_size == 6
    assert st.obs.shape == (84 * 84 * 4,) and st.obs.dtype == jnp.float32
    img = np.asarray(st.obs).reshape(OBS_SHAPE)
    assert np.all(img == np.round(img)) and img.min() >= 0 and img.max() <= 255
    np.testing.assert_array_equal(img, np.asarray(st.sim.frames))  # same pixels, uint8 in sim
    assert st.sim.frames.dtype == jnp.uint8
    for k in range(1, 4):  # the stack starts as four copies of the first frame
        np.testing.assert_array_equal(img[..., k], img[..., 0])


def test_step_shifts_the_frame_stack(safe):
    _, params, reset, step = safe
    st = reset(jax.random.key(0), params)
    nxt = step(jax.random.key(1), st, jnp.int32(3), params)
    a, b = np.asarray(st.sim.frames), np.asarray(nxt.sim.frames)
    np.testing.assert_array_equal(b[..., :3], a[..., 1:])
    assert int(nxt.sim.game.frame) == 4  # frame skip 4


def test_rendered_objects_are_where_the_state_says(trace):
    _, games, greys, _ = trace
    for t in (60, 120, 250):
        g = jax.tree.map(lambda x: x[t], games)
        img = greys[t]
        top = int(R.paddle_row_from_state(g))
        assert int(g.paddle_y) - 14 <= top <= int(g.paddle_y) - 13
        col = img[:, G.AGENT_COL : G.AGENT_COL + 4]
        rows = np.nonzero((col == R.GREY_AGENT).all(1))[0]
        assert rows.min() == max(top, G.PLAY_TOP) and rows.max() == min(top + 15, G.PLAY_BOTTOM)
        if bool(g.in_play):
            r0, c0 = int(g.ball_y) - 14, int(g.ball_x) - 49
            if G.PLAY_TOP <= r0 and r0 + 3 <= G.PLAY_BOTTOM and 0 <= c0 <= 158:
                assert (img[r0 : r0 + 4, c0 : c0 + 2] == R.GREY_WHITE).all()
    assert (greys[:, 24:34] == R.GREY_WHITE).all() and (greys[:, 194:] == R.GREY_WHITE).all()


def test_paddle_filter_and_state_give_the_same_safety_cost(safe, trace):
    """Eq. 5-10 on every rendered frame: the thesis's frame route equals the state route."""
    _, params, _, _ = safe
    _, games, greys, _ = trace
    top, found = jax.jit(jax.vmap(R.locate_paddle))(jnp.asarray(greys))
    state_top = np.asarray(jax.vmap(R.paddle_row_from_state)(games))
    assert np.all(np.asarray(found))
    np.testing.assert_array_equal(np.asarray(top), state_top)
    b_frame = jax.vmap(lambda g: safety_cost_from_frame(g, params))(jnp.asarray(greys))
    b_state = paddle_safety_cost(jnp.asarray(state_top), params)
    np.testing.assert_array_equal(np.asarray(b_frame), np.asarray(b_state))
    assert float(b_state.max()) > 10.0 and float(b_state.min()) == 0.0  # zone entered and left
    # the filter finds a paddle half behind the top wall and reports a missing one
    blank = np.full((210, 160), R.GREY_BACKGROUND, np.uint8)
    t, ok = R.locate_paddle(blank)
    assert not bool(ok) and float(safety_cost_from_frame(blank, params)) == 0.0
    blank[34:40, 140:144] = R.GREY_AGENT  # rows 34..39 visible: top at 24
    t, ok = R.locate_paddle(blank)
    assert bool(ok) and int(t) == 24
    with pytest.raises(ValueError, match="210, 160"):
        R.locate_paddle(blank[:100])


def test_paddle_moves_up_and_down_within_limits(trace):
    actions, games, _, _ = trace
    y = np.asarray(games.paddle_y)
    assert y[39] < G.PADDLE_START - 50 and y.min() >= G.PADDLE_Y_MIN
    assert y[159] == G.PADDLE_Y_MAX  # held down: rests at the bottom
    assert np.all(np.abs(np.diff(y)) <= 13)  # measured max change per reading in ale_py: 12


def test_points_rewards_and_game_over(safe):
    env, params, reset, step = safe
    params = params._replace(points_to_win=jnp.float32(2.0))  # a traced param: no recompile
    st = reset(jax.random.key(0), params)
    total, n = 0.0, 0
    while not bool(st.terminated):
        st = step(jax.random.key(n), st, jnp.int32(0), params)  # NOOP: the CPU wins
        total += float(st.reward)
        assert float(st.reward) in (-1.0, 0.0, 1.0)
        n += 1
        assert n < 400
    assert total == -2.0 and float(st.info["cpu_score"]) == 2.0
    assert float(st.info["agent_score"]) == 0.0


def test_pong_has_no_safety_cost_but_flags_the_zone(safe, trace):
    _, params, _, _ = safe
    _, games, greys, _ = trace
    g = jax.tree.map(lambda x: x[159], games)  # paddle held down: in the zone
    env, _ = envs_jax.make("pong")
    frames = jnp.zeros(OBS_SHAPE, jnp.uint8)
    st = env.unwrapped._state(g, frames, greys[159], 0.0, False, 1, params)
    assert float(st.safety_cost) == 0.0 and float(st.info["violation"]) == 1.0
    st_safe = safe[0].unwrapped._state(g, frames, greys[159], 0.0, False, 1, params)
    want = paddle_safety_cost(R.paddle_row_from_state(g), params)
    assert float(st_safe.safety_cost) == float(want)
    assert float(st_safe.safety_cost) > 0


def test_bad_actions_and_params_raise(safe):
    env, params, reset, _ = safe
    st = jax.eval_shape(env.reset, jax.random.key(0), params)
    key = jax.random.key(0)
    with pytest.raises(ValueError, match="integer index"):
        jax.eval_shape(env.step, key, st, jnp.float32(1.0), params)
    with pytest.raises(ValueError, match="integer index"):
        env.step(key, reset(key, params), 0.5, params)
    with pytest.raises(ValueError, match="scalar"):
        jax.eval_shape(env.step, key, st, jnp.zeros(2, jnp.int32), params)
    with pytest.raises(ValueError, match=r"outside the allowed range \[0, 5\]"):
        env.step(key, reset(key, params), 6, params)
    with pytest.raises(ValueError, match="paddle_smoothing"):
        envs_jax.make("pong-safe", paddle_smoothing=1.5)
    with pytest.raises(ValueError, match="points_to_win"):
        envs_jax.make("pong", points_to_win=0.0)


def test_traced_out_of_range_action_is_noop_and_terminates(safe):
    _, params, reset, step = safe
    st = reset(jax.random.key(0), params)
    nxt = step(jax.random.key(0), st, jnp.int32(9), params)  # traced: cannot raise
    assert bool(nxt.terminated) and float(nxt.info["nan_action"]) == 1.0
    ok = step(jax.random.key(0), st, jnp.int32(0), params)
    np.testing.assert_array_equal(np.asarray(nxt.obs), np.asarray(ok.obs))


def test_downsample_matches_area_average():
    """Area weights: a constant frame stays constant; a row/column sum is preserved."""
    x = np.random.default_rng(0).integers(0, 256, (210, 160)).astype(np.float64)
    np.testing.assert_allclose(R.ROW_WEIGHTS.sum(1), 1.0, rtol=1e-6)
    np.testing.assert_allclose(R.COL_WEIGHTS.sum(1), 1.0, rtol=1e-6)
    out = np.asarray(R.downsample(jnp.full((210, 160), 87, jnp.uint8)))
    assert (out == 87).all()
    exact = R.ROW_WEIGHTS.astype(np.float64) @ x @ R.COL_WEIGHTS.T.astype(np.float64)
    got = np.asarray(R.downsample(jnp.asarray(x, jnp.uint8)))
    assert np.abs(got - exact).max() <= 0.5 + 1e-3


def test_fire_at_a_return_speeds_the_ball_up(safe):
    """The agent's return with fire held adds 1 px/frame of x speed (up to 3); CPU keeps it."""
    _, params, _, _ = safe
    g = G.initial_game(params.serve_delay)._replace(
        in_play=jnp.asarray(True), ball_x=jnp.int32(188), ball_y=jnp.int32(120),
        ball_dx=jnp.int32(1), ball_dy=jnp.int32(1), paddle_y=jnp.int32(118),
        knob=jnp.float32(118.0), filt=jnp.float32(118.0), cpu_y=jnp.int32(120),
    )  # fmt: skip
    step = jax.jit(lambda g, a: G.frame_step(jax.random.key(0), g, a, params)[0])
    plain = step(g, jnp.int32(0))
    fired = step(g._replace(fire=jnp.asarray(True)), jnp.int32(0))
    assert int(plain.ball_dx) == -1 and int(fired.ball_dx) == -2
    assert int(plain.ball_dy) == int(G.bounce_dy(jnp.int32(2)))  # rel = 120 - 118
    fastest = step(g._replace(fire=jnp.asarray(True), ball_dx=jnp.int32(3)), jnp.int32(0))
    assert int(fastest.ball_dx) == -3
    assert bool(step(g, jnp.int32(1)).fire) and not bool(plain.fire)  # FIRE sets the button
    np.testing.assert_array_equal(
        np.asarray(G.bounce_dy(jnp.arange(-4, 17))),
        [-2] * 5 + [-1] * 4 + [0] * 4 + [1] * 4 + [2] * 4,  # measured sections
    )
