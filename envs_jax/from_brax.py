"""Adapter: a brax environment (e.g. brax's MJX ``ant``) as an ``envs_jax`` env.

Used by ``benchmarks/onpolicy.py`` so that lyajax's PPO and brax's own PPO train on the
very same physics (brax's env, brax's solver settings). The brax ``State`` is kept whole in
``EnvState.sim``; ``reward`` is brax's reward; the task cost and the safety cost are 0
(brax envs are reward MDPs; reward-maximising PPO is what is benchmarked). brax's ``done``
is a true termination; the time limit is our ``TimeLimit`` (brax's trainers use
``episode_length`` in their own wrapper, 1000 by default). brax must be installed (it is a
benchmark-only extra); importing this module does not import brax.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from envs_jax.base import check_action, make_state
from envs_jax.wrappers import TimeLimit


class FromBrax:
    """Wrap a brax ``Env`` (``reset(rng)``, ``step(state, action)``) in our protocol."""

    costly_reset = True  # reset = a physics forward pass (lyajax.rollout.reset_per_step)

    def __init__(self, brax_env: Any, name: str = "brax", max_steps: int = 1000):
        self.env = brax_env
        self.name = f"brax:{name}"
        self.obs_size = int(brax_env.observation_size)
        self.action_size = int(brax_env.action_size)
        self.max_steps = int(max_steps)

    def default_params(self):
        return jnp.zeros((), jnp.float32)  # brax envs carry their parameters in the model

    def reset(self, key, params):
        s = self.env.reset(key)
        return make_state(s.obs, s)

    def step(self, key, state, action, params):
        action = check_action(action, self.action_size, self.name)
        s = self.env.step(state.sim, jnp.clip(action, -1.0, 1.0))
        return make_state(s.obs, s, reward=s.reward, terminated=s.done > 0, t=state.t + 1)


def make(name: str = "ant", max_steps: int = 1000, **kwargs: Any):
    """``brax.envs.get_environment(name, backend="mjx", **kwargs)`` wrapped, with params."""
    from brax import envs as brax_envs

    kwargs.setdefault("backend", "mjx")
    env = TimeLimit(FromBrax(brax_envs.get_environment(name, **kwargs), name, max_steps), max_steps)
    return env, env.default_params()
