"""env_step auto-reset semantics and masked evaluation, on a tiny counter env."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.base import make_state
from envs_jax.wrappers import TimeLimit
from lyajax.rollout import env_step, evaluate, reset_per_step


class Counter:
    """obs = [position]; action adds to position; terminates when position >= 3.

    reward = action, cost = 1, safety_cost = position > 1 (and violation flag).
    """

    name, obs_size, action_size, max_steps = "counter", 1, 1, 5

    def default_params(self):
        return ()

    def reset(self, key, params):
        return make_state(jnp.zeros(1), jnp.zeros(1), info={"violation": 0.0})

    def step(self, key, state, action, params):
        pos = state.sim + action
        return make_state(
            pos,
            pos,
            reward=action[0],
            cost=1.0,
            safety_cost=(pos[0] > 1).astype(jnp.float32),
            terminated=pos[0] >= 3,
            t=state.t + 1,
            info={"violation": (pos[0] > 1).astype(jnp.float32)},
        )


def test_env_step_records_true_next_obs_and_resets():
    env = TimeLimit(Counter(), 5)
    st = env.reset(jax.random.key(0), ())
    obs_seen, next_seen = [], []
    for i in range(4):
        st, tr, _ = env_step(env, (), jax.random.key(i), st, jnp.ones(1))
        obs_seen.append(float(tr.obs[0]))
        next_seen.append(float(tr.next_obs[0]))
    # 0->1->2->3 (terminal, true next obs 3 recorded), then reset to 0 and 0->1
    assert next_seen == [1.0, 2.0, 3.0, 1.0]
    assert obs_seen == [0.0, 1.0, 2.0, 0.0]


def test_env_step_truncation_flags():
    env = TimeLimit(Counter(), 2)
    st = env.reset(jax.random.key(0), ())
    st, tr1, _ = env_step(env, (), jax.random.key(1), st, jnp.zeros(1))
    st, tr2, _ = env_step(env, (), jax.random.key(2), st, jnp.zeros(1))
    assert float(tr1.truncated) == 0.0 and float(tr2.truncated) == 1.0
    assert float(tr2.terminated) == 0.0
    assert int(st.t) == 0  # auto-reset after truncation


def test_evaluate_masks_after_episode_end():
    env = TimeLimit(Counter(), 5)
    out = jax.jit(
        lambda k: evaluate(env, (), lambda key, obs: jnp.ones(1), k, num_episodes=4, max_steps=10)
    )(jax.random.key(0))
    # terminates after 3 steps: return 3, cost 3, safety cost only at pos 2 and 3 -> 2
    np.testing.assert_allclose(out["eval/length"], 3.0)
    np.testing.assert_allclose(out["eval/return"], 3.0)
    np.testing.assert_allclose(out["eval/cost"], 3.0)
    np.testing.assert_allclose(out["eval/safety_cost"], 2.0)
    np.testing.assert_allclose(out["eval/violation_rate"], 1.0)


def test_evaluate_truncates_at_time_limit():
    env = TimeLimit(Counter(), 4)
    out = evaluate(env, (), lambda key, obs: jnp.zeros(1), jax.random.key(0), 2, max_steps=10)
    np.testing.assert_allclose(out["eval/length"], 4.0)
    np.testing.assert_allclose(out["eval/violation_rate"], 0.0)


def test_env_step_restarts_from_a_given_fresh_state():
    """With ``fresh`` the episode end restarts from that state, not from env.reset."""
    env = TimeLimit(Counter(), 5)
    st = env.reset(jax.random.key(0), ())
    fresh = env.reset(jax.random.key(1), ())._replace(obs=jnp.full(1, -7.0), sim=jnp.full(1, -7.0))
    for i in range(3):  # 0 -> 1 -> 2 -> 3 terminal
        st, tr, _ = env_step(env, (), jax.random.key(i), st, jnp.ones(1), fresh)
    assert float(tr.next_obs[0]) == 3.0 and float(tr.terminated) == 1.0
    assert float(st.obs[0]) == -7.0  # restarted from ``fresh``
    st, tr, _ = env_step(env, (), jax.random.key(9), st, jnp.ones(1), fresh)
    assert float(tr.obs[0]) == -7.0 and float(tr.next_obs[0]) == -6.0


def test_reset_per_step_modes():
    class Costly(Counter):
        costly_reset = True

    assert reset_per_step(Counter()) and not reset_per_step(Costly())
    assert not reset_per_step(TimeLimit(Costly(), 5))  # wrappers forward the attribute
    assert reset_per_step(Costly(), "per_step") and not reset_per_step(Counter(), "per_iteration")
    with pytest.raises(ValueError, match="reset mode"):
        reset_per_step(Counter(), "sometimes")
