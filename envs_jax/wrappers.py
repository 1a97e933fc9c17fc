"""Environment wrappers: TimeLimit, ActionRepeat, impulse and periodic disturbances, and a
hook that replaces the safety cost by a parameterised function of the observation.

A wrapper is itself an env (same protocol) and forwards unknown attributes to the
wrapped env, so ``env.unwrapped`` style access works through ``.env``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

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


class CostHookParams(NamedTuple):
    """Params of :class:`SafetyCostHook`: the wrapped env's and the hook's own.

    Attributes:
        env: the wrapped env's params.
        cost: the hook's parameters, any pytree of arrays (e.g. a trained model's weights).
    """

    env: Any
    cost: Any


class SafetyCostHook(Wrapper):
    """Replaces ``safety_cost`` by ``cost_fn(params.cost, obs)`` of the state after each step.

    The hook's parameters live in the env params (:class:`CostHookParams`), not in the
    wrapper object: they are inputs of the compiled program like every other env param,
    so a training run can take them as a ``jit`` argument, ``vmap`` over one set per seed,
    or swap them without a recompile. The wrapped env's own safety cost is kept as
    ``info["true_safety_cost"]`` (0.0 at reset), so a run trained on the hooked cost can be
    scored on the original one; reward, task cost, termination and the other ``info`` keys
    (e.g. ``violation``) are the wrapped env's. Wrap outside wrappers that read fields of
    the params (the disturbance wrappers).

    Args:
        env: the env to wrap.
        cost_fn: ``cost_fn(cost_params, obs [obs_size]) -> []`` float32, >= 0.
        cost_params: the default ``params.cost`` of :meth:`default_params` (or ``None``).
    """

    def __init__(self, env: Any, cost_fn, cost_params: Any = None):
        super().__init__(env)
        self.cost_fn = cost_fn
        self.cost_params = cost_params

    def default_params(self) -> CostHookParams:
        return CostHookParams(self.env.default_params(), self.cost_params)

    def reset(self, key, params: CostHookParams) -> EnvState:
        state = self.env.reset(key, params.env)
        info = dict(state.info) | {"true_safety_cost": jnp.asarray(state.safety_cost, jnp.float32)}
        return state._replace(info=info)

    def step(self, key, state, action, params: CostHookParams) -> EnvState:
        nxt = self.env.step(key, state, action, params.env)
        cost = jnp.asarray(self.cost_fn(params.cost, nxt.obs), nxt.safety_cost.dtype)
        info = dict(nxt.info) | {"true_safety_cost": nxt.safety_cost}
        return nxt._replace(safety_cost=cost, info=info)
