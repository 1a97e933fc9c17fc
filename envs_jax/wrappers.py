"""Environment wrappers: TimeLimit, ActionRepeat, impulse and periodic disturbances.

A wrapper is itself an env (same protocol) and forwards unknown attributes to the
wrapped env, so ``env.unwrapped`` style access works through ``.env``.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from envs_jax.base import EnvState


class Wrapper:
    """Base wrapper: forwards everything to ``self.env``."""

    def __init__(self, env: Any):
        self.env = env

    def __getattr__(self, name: str) -> Any:
        if name == "env":  # not set yet (pickle and copy build the object bare): no recursion
            raise AttributeError(name)
        return getattr(self.env, name)

    @property
    def unwrapped(self) -> Any:
        return getattr(self.env, "unwrapped", self.env)

    def default_params(self):
        return self.env.default_params()

    def reset(self, key: jax.Array, params: Any) -> EnvState:
        return self.env.reset(key, params)

    def step(self, key: jax.Array, state: EnvState, action: jax.Array, params: Any) -> EnvState:
        return self.env.step(key, state, action, params)


class TimeLimit(Wrapper):
    """Sets ``truncated`` once ``t >= max_steps`` (unless the step terminated)."""

    def __init__(self, env: Any, max_steps: int):
        super().__init__(env)
        if max_steps <= 0:
            raise ValueError(f"TimeLimit: max_steps must be > 0, got {max_steps}")
        self.max_steps = int(max_steps)

    def step(self, key, state, action, params):
        nxt = self.env.step(key, state, action, params)
        truncated = jnp.logical_and(nxt.t >= self.max_steps, jnp.logical_not(nxt.terminated))
        return nxt._replace(truncated=jnp.logical_or(nxt.truncated, truncated))


class ActionRepeat(Wrapper):
    """Repeats an action ``repeat`` times; sums reward, cost AND safety cost.

    Stops accumulating once the inner episode has ended (terminated or truncated);
    later inner steps are computed but masked out, so the returned state is the
    one at the end of the episode.
    """

    def __init__(self, env: Any, repeat: int):
        super().__init__(env)
        if repeat < 1:
            raise ValueError(f"ActionRepeat: repeat must be >= 1, got {repeat}")
        self.repeat = int(repeat)

    def step(self, key, state, action, params):
        def body(carry, k):
            st, acc, done = carry
            nxt = self.env.step(k, st, action, params)
            new_st = jax.tree.map(lambda a, b: jnp.where(done, a, b), st, nxt)
            gain = jnp.where(done, 0.0, jnp.stack([nxt.reward, nxt.cost, nxt.safety_cost]))
            done = done | nxt.terminated | nxt.truncated
            return (new_st, acc + gain, done), None

        keys = jax.random.split(key, self.repeat)
        zero = jnp.zeros(3, jnp.float32)
        (st, acc, _), _ = jax.lax.scan(body, (state, zero, jnp.asarray(False)), keys)
        return st._replace(reward=acc[0], cost=acc[1], safety_cost=acc[2])


class ImpulseDisturbance(Wrapper):
    """Adds one impulsive disturbance of magnitude ``magnitude`` at step ``at_step``.

    The direction follows the thesis code (reference notes §3): the env's
    ``disturbance_direction(state, action)``; for CartPole that is sign(x), a force
    that pushes the cart further from the origin; for action-disturbed envs it is
    -sign(a). The disturbance enters through the env's ``params.disturbance`` for
    exactly the one step that starts at ``t == at_step``.
    """

    def __init__(self, env: Any, magnitude: float, at_step: int):
        super().__init__(env)
        self.magnitude = float(magnitude)
        self.at_step = int(at_step)

    def step(self, key, state, action, params):
        direction = self.env.disturbance_direction(state, action)
        on = (state.t == self.at_step).astype(jnp.float32)
        d = on * self.magnitude * direction
        return self.env.step(key, state, action, params._replace(disturbance=d))


class PeriodicDisturbance(Wrapper):
    """Sinusoidal disturbance ``magnitude * sin(2 pi t / period + phase)``.

    The LAC-paper ``various_disturbance`` protocol (notes §3) draws the phase per episode
    from U(0, pi): construct one wrapper per phase. The disturbance is applied along every
    component of ``params.disturbance`` (the cart force for CartPole, the action for
    action-disturbed envs).
    """

    def __init__(self, env: Any, magnitude: float, period: float, phase: float = 0.0):
        super().__init__(env)
        if period <= 0:
            raise ValueError(f"PeriodicDisturbance: period must be > 0, got {period}")
        self.magnitude = float(magnitude)
        self.period = float(period)
        self.phase = float(phase)

    def step(self, key, state, action, params):
        t = state.t.astype(jnp.float32)
        axis = jnp.ones_like(jnp.asarray(params.disturbance, jnp.float32))
        d = self.magnitude * jnp.sin(2.0 * jnp.pi * t / self.period + self.phase) * axis
        return self.env.step(key, state, action, params._replace(disturbance=d))
