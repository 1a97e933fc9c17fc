"""``train/diverged`` and ``eval/diverged``: both loops and the evaluation count the env steps
whose physics diverged (``info["diverged"]``). Envs without the flag get no such metric:
checked in ``test_off_policy.py`` / ``test_on_policy.py`` (their toy envs have none).

The toy env stands in for an MJX task with its guard (``envs_jax.mjx.base``): every 5th step
of an episode "blows up" -- the guard has already discarded it, so the signals are finite,
the step is truncated and flagged -- so the expected counts are exact.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.base import make_state
from lyajax import metrics as M
from lyajax import rollout
from lyajax.agents import ppo, sac
from lyajax.train import off_policy, on_policy

EVERY = 5  # an episode's 5th step diverges


class BlowUpEnv:
    """obs = (t / 20, 0); reward -1, cost 1; step t % 5 == 0 diverges (truncated, flagged)."""

    name = "blow-up"
    obs_size = 2
    action_size = 1
    max_steps = 20

    def __init__(self, flag: bool = True, costly: bool = False):
        self.flag, self.costly_reset = flag, costly

    def default_params(self):
        return ()

    def _state(self, t, diverged):
        info = {"violation": 0.0} | ({"diverged": diverged} if self.flag else {})
        obs = jnp.stack([t / self.max_steps, 0.0])
        return make_state(obs, jnp.zeros(()), reward=-1.0, cost=1.0, truncated=diverged | (t >= 20),
                          t=t, info=info)  # fmt: skip

    def reset(self, key, params):
        return self._state(jnp.zeros((), jnp.int32), jnp.asarray(False))

    def step(self, key, state, action, params):
        t = state.t + 1
        return self._state(t, (t % EVERY == 0) & self.flag)


OFF = off_policy.OffPolicyConfig(
    num_envs=2, total_steps=80, steps_per_iter=20, grad_steps_per_iter=1, batch_size=8,
    buffer_size=80, warmup_steps=20, eval_every=40, eval_episodes=3,
)  # fmt: skip
ON = on_policy.OnPolicyConfig(num_envs=2, unroll_length=10, total_steps=80, eval_every=40)


def _off(env):
    agent = sac.make(2, 1, sac.Config(hidden=(4,), target_entropy=-1.0))
    return jax.jit(off_policy.make_train(env, (), agent, OFF).train)(jax.random.key(0))[1]


def _on(env):
    cfg = dataclasses.replace(ppo.Config(), num_minibatches=2, num_epochs=1, hidden=(4,))
    agent = ppo.make(2, 1, cfg)
    return jax.jit(on_policy.make_train(env, (), agent, ON).train)(jax.random.key(0))[1]


@pytest.mark.parametrize("costly", [False, True], ids=["per-step-resets", "per-iteration"])
def test_off_policy_counts_every_diverged_step(costly):
    m = _off(BlowUpEnv(costly=costly))
    # 40 env steps per chunk = 20 per env = 4 episodes of 5 steps, each ending diverged
    np.testing.assert_array_equal(m[M.DIVERGED], [40 / EVERY] * 2)
    np.testing.assert_array_equal(m[M.EVAL_DIVERGED], [3, 3])  # every eval episode
    np.testing.assert_allclose(m[M.EVAL_LENGTH], EVERY)


def test_on_policy_counts_every_diverged_step():
    m = _on(BlowUpEnv(costly=True))
    np.testing.assert_array_equal(m[M.DIVERGED], [40 / EVERY] * 2)
    np.testing.assert_array_equal(m[M.EVAL_DIVERGED], [10] * 2)  # 10 eval episodes (default)


def test_evaluate_counts_diverged_episodes_only_while_alive():
    env = BlowUpEnv()
    policy = lambda k, obs: jnp.zeros(1)
    out = jax.jit(lambda k: rollout.evaluate(env, (), policy, k, 4, 12))(jax.random.key(0))
    assert float(out[M.EVAL_DIVERGED]) == 4.0  # one per episode, none after it ended
    assert float(out[M.EVAL_LENGTH]) == EVERY
