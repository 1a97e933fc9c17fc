"""Evaluation protocols on hand-checkable envs, and against a plain stepping loop."""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.base import EnvState
from lyajax.evaluation import protocols as P
from lyajax.evaluation import summary
from lyajax.evaluation.episodes import evaluate_grid, run_episode


class LineParams(NamedTuple):
    limit: jax.Array  # terminate when |x| > limit
    pull: jax.Array  # the policy's step towards 0 (see act below)
    disturbance: jax.Array


class Line:
    """x_{t+1} = x_t + a + d; reward = d (signed), cost = |d|, safety cost max(0, |x| - 1).

    obs = [x, d of the last step]. So the return is the signed sum of the disturbance
    and ``peak_obs[1]`` its largest magnitude: a disturbance can be read off exactly.
    """

    obs_size, action_size, max_steps = 2, 1, 50

    def default_params(self):
        return LineParams(jnp.float32(100.0), jnp.float32(0.0), jnp.float32(0.0))

    def reset(self, key, params):
        del key
        x = jnp.float32(3.0)
        return EnvState(
            jnp.stack([x, 0.0]),
            *(jnp.float32(0),) * 3,
            jnp.asarray(False),
            jnp.asarray(False),
            jnp.int32(0),
            x,
            {},
        )

    def step(self, key, state, action, params):
        d = params.disturbance
        x = state.sim + action[0] + d
        t = state.t + 1
        return EnvState(
            jnp.stack([x, d]),
            d,
            jnp.abs(d),
            jnp.maximum(jnp.abs(x) - 1.0, 0.0),
            jnp.abs(x) > params.limit,
            t >= self.max_steps,
            t,
            x,
            {},
        )

    def disturbance_direction(self, state, action):
        return jnp.sign(state.sim)


def still(key, state, obs, deterministic=True):
    return jnp.zeros(1), {}


def towards_zero(key, state, obs, deterministic=True):
    """Moves x by at most 0.5 per step towards 0.5 (so sign(x) stays +1)."""
    return -jnp.clip(obs[:1] - 0.5, -0.5, 0.5), {}


def episode(dist, params=None, act=still, key=0):
    env = Line()
    p = env.default_params() if params is None else params
    return run_episode(env, p, act, None, dist, jax.random.key(key), env.max_steps)


def test_impulse_acts_at_exactly_one_step_along_sign_x():
    rec = episode(P.make_disturbance(impulse=7.0, impulse_at=10))
    assert float(rec.ret) == pytest.approx(7.0)  # one step, sign(x) = +1 (x0 = 3)
    assert float(rec.cost) == pytest.approx(7.0)
    assert float(rec.peak_obs[0]) == pytest.approx(10.0)  # x: 3 + 7
    env, p = Line(), Line().default_params()
    st, seen = env.reset(None, p), []
    for t in range(env.max_steps):  # plain loop: d = F sign(x) only at t == 10
        d = jnp.float32(7.0) * jnp.sign(st.sim) if t == 10 else jnp.float32(0.0)
        st = env.step(None, st, jnp.zeros(1), p._replace(disturbance=d))
        seen.append(float(st.obs[1]))
    assert seen.index(7.0) == 10 and sum(abs(v) for v in seen) == 7.0


def test_impulse_direction_follows_negative_x():
    env = Line()
    start = env.reset(None, env.default_params())
    neg = start._replace(sim=jnp.float32(-2.0))
    d = P.disturbance_at(
        P.make_disturbance(impulse=5.0, impulse_at=0),
        jnp.int32(0),
        env.disturbance_direction(neg, jnp.zeros(1)),
        0.0,
        jnp.float32(0),
    )
    assert float(d) == -5.0


def test_constant_impulse_every_20_steps_including_t0():
    rec = episode(P.make_disturbance(impulse=1.0, impulse_every=20))
    assert float(rec.cost) == pytest.approx(3.0)  # t = 0, 20, 40 of 50


def test_sinusoid_values_and_random_phase():
    d = P.make_disturbance(sin_amplitude=2.0, sin_period=8.0)
    a, b = episode(d, key=0), episode(d, key=1)
    assert 2.0 * math.cos(math.pi / 8) <= float(a.peak_obs[1]) <= 2.0 + 1e-6
    assert float(a.ret) != float(b.ret)  # phase drawn per episode
    assert float(episode(d, key=0).ret) == float(a.ret)  # same key, same phase


def test_death_is_termination_and_length():
    params = Line().default_params()._replace(limit=jnp.float32(5.0))
    rec = episode(P.make_disturbance(impulse=4.0, impulse_at=5), params)
    assert float(rec.terminated) == 1.0 and float(rec.length) == 6.0
    rec = episode(P.make_disturbance(), params)
    assert float(rec.terminated) == 0.0 and float(rec.length) == 50.0


def test_recovery_entry_and_exit():
    # x0 = 3 moves 0.5 per step towards 0.5: |x| <= 1 first after step 4 (x = 1.0)
    rec = episode(P.make_disturbance(), act=towards_zero)
    assert float(rec.entry_step) == 4.0 and float(rec.exits) == 0.0
    assert float(rec.final_safety_cost) == 0.0
    rec = episode(P.make_disturbance(impulse=10.0, impulse_at=20), act=towards_zero)
    assert float(rec.entry_step) == 4.0 and float(rec.exits) == 1.0  # pushed out again
    never = episode(P.make_disturbance())  # still: stays at x = 3
    assert float(never.entry_step) == 51.0 and float(never.final_safety_cost) == 2.0


def test_grid_matches_single_episodes_and_shares_keys():
    env = Line()
    conds = P.grid(
        [
            ("a", {}, P.make_disturbance(impulse=1.0, impulse_at=3)),
            ("b", {}, P.make_disturbance(sin_amplitude=1.0, sin_period=5.0)),
        ],
        [("limit", [2.0, 100.0])],
    )
    assert [c.label for c in conds] == ["a limit=2", "a limit=100", "b limit=2", "b limit=100"]
    dist, params = P.stack_conditions(conds, env.default_params())
    keys = jax.random.split(jax.random.key(1), 6).reshape(2, 3)
    rec = evaluate_grid(env, towards_zero, dist, params, jnp.zeros(2), keys, env.max_steps)
    assert rec.ret.shape == (4, 2, 3) and rec.peak_obs.shape == (4, 2, 3, 2)
    one = run_episode(
        env,
        env.default_params()._replace(limit=jnp.float32(2.0)),
        towards_zero,
        None,
        conds[2].disturbance,
        keys[1, 2],
        env.max_steps,
    )
    np.testing.assert_allclose(rec.ret[2, 1, 2], one.ret, rtol=1e-6)


def test_cartpole_impulse_equals_wrapper_loop():
    """The grid's impulse on CartPole equals ImpulseDisturbance stepped by hand."""
    env, params = envs_jax.make("cartpole-cost", force_noise=0.0)
    dist = P.make_disturbance(impulse=90.0, impulse_at=30)
    rec = run_episode(env, params, still, None, dist, jax.random.key(3), 60)
    k_reset, _, k_run = jax.random.split(jax.random.key(3), 3)
    wrapped = envs_jax.wrappers.ImpulseDisturbance(env, 90.0, 30)
    st, cost = env.reset(k_reset, params), 0.0
    for k in jax.random.split(k_run, 60):
        st = wrapped.step(jax.random.split(k)[1], st, jnp.zeros(1), params)
        cost += float(st.cost)
        if st.terminated or st.truncated:
            break
    assert float(rec.cost) == pytest.approx(cost, rel=1e-5)


def test_bad_protocol_values():
    with pytest.raises(ValueError, match="impulse = -1"):
        P.make_disturbance(impulse=-1.0)
    with pytest.raises(ValueError, match="finite"):
        P.parse_floats("80,nan", "--impulse")
    with pytest.raises(ValueError, match="fields: limit, pull, disturbance"):
        P.parse_sweep("lenght=1,2", Line().default_params())
    with pytest.raises(ValueError, match="expected comma-separated"):
        P.parse_floats("80,abc", "--impulse")


def test_intervals():
    assert summary.wilson(0, 100)[0] == 0.0 and summary.wilson(0, 100)[1] == pytest.approx(
        0.037, abs=1e-3
    )
    lo, hi = summary.t_interval(np.array([0.0, 0.1, 0.2]))
    assert lo == pytest.approx(0.1 - 4.303 * 0.1 / math.sqrt(3), rel=1e-6) and hi > 0.1
