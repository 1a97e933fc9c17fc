"""Core environment protocol of ``envs_jax``.

Every environment is a pure function pair ``reset(key, params)`` /
``step(key, state, action, params)`` over an :class:`EnvState` pytree. Policies act
in ``[-1, 1]^action_size``; each env rescales to its physical range. ``step`` never
resets: auto-reset lives in the trainer's rollout (``lyajax.rollout``).
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import jax
import jax.numpy as jnp


class EnvState(NamedTuple):
    """State of one environment after a reset or a step.

    Attributes:
        obs: ``[obs_size]`` float32 observation.
        reward: ``[]`` r(s, a), maximised by reward-based baselines.
        cost: ``[]`` c(s, a) >= 0, the MDP cost that LAC minimises.
        safety_cost: ``[]`` b(s, a) >= 0, the CMDP constraint signal.
        terminated: ``[]`` bool, true terminal (no bootstrap).
        truncated: ``[]`` bool, time limit (bootstrap).
        t: ``[]`` int32 step counter within the episode.
        sim: env-specific pytree (ODE state, mjx.Data, targets, ...).
        info: dict with fixed keys of scalars, for logging only.
    """

    obs: jax.Array
    reward: jax.Array
    cost: jax.Array
    safety_cost: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    t: jax.Array
    sim: Any
    info: dict


class Box(NamedTuple):
    """A box space: ``low <= x <= high`` elementwise, float32."""

    low: Any
    high: Any
    shape: tuple

    def contains(self, x) -> bool:
        x = jnp.asarray(x)
        return bool(x.shape == self.shape and jnp.all(x >= self.low) and jnp.all(x <= self.high))


class Discrete(NamedTuple):
    """A discrete space with ``n`` actions ``0..n-1``."""

    n: int
    shape: tuple = ()


@runtime_checkable
class Env(Protocol):
    """The environment protocol (see DESIGN.md §4).

    Optional attribute: ``costly_reset`` (default False) -- True where ``reset`` is expensive
    (a physics forward pass: the MJX tasks, brax envs); training loops may then draw reset
    states once per iteration instead of on every step (``lyajax.rollout.reset_per_step``).
    Optional attribute: ``map_dims`` -- the two observation dims a 2-D state map shows by
    default (``lyajax certify``'s residual map; absent: the first two).
    """

    name: str
    obs_size: int
    action_size: int
    max_steps: int

    def default_params(self) -> Any: ...

    def reset(self, key: jax.Array, params: Any) -> EnvState: ...

    def step(self, key: jax.Array, state: EnvState, action: jax.Array, params: Any) -> EnvState: ...


def f32(x) -> jax.Array:
    """Strong-typed float32 array (avoids weak types that cause recompiles)."""
    return jnp.asarray(x, dtype=jnp.float32)


def check_action(action: jax.Array, action_size: int, env_name: str) -> jax.Array:
    """Validate an action's shape at trace time and cast it to float32.

    Raises:
        ValueError: if the action's shape is not ``(action_size,)``.
    """
    action = jnp.asarray(action)
    if action.shape != (action_size,):
        raise ValueError(
            f"{env_name}: action must have shape ({action_size},), got {action.shape}; "
            "step() takes one env's action - vmap it for batches"
        )
    return action.astype(jnp.float32)


def make_state(
    obs,
    sim,
    *,
    reward=0.0,
    cost=0.0,
    safety_cost=0.0,
    terminated=False,
    truncated=False,
    t=0,
    info: dict | None = None,
) -> EnvState:
    """Build an :class:`EnvState` with canonical dtypes (float32 / bool / int32)."""
    return EnvState(
        obs=f32(obs),
        reward=f32(reward),
        cost=f32(cost),
        safety_cost=f32(safety_cost),
        terminated=jnp.asarray(terminated, dtype=jnp.bool_),
        truncated=jnp.asarray(truncated, dtype=jnp.bool_),
        t=jnp.asarray(t, dtype=jnp.int32),
        sim=sim,
        info={k: f32(v) for k, v in (info or {}).items()},
    )


def scale_action(action: jax.Array, low, high) -> jax.Array:
    """Map a policy action in [-1, 1] to [low, high] (clipping first)."""
    a = jnp.clip(action, -1.0, 1.0)
    return f32(low) + (a + 1.0) * 0.5 * (f32(high) - f32(low))


def sanitize_action(action: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Replace non-finite action entries by 0 and report whether any were found.

    The documented NaN policy of every ``envs_jax`` env: a NaN (or inf) action is
    never integrated into the state. The physics is stepped with that entry set to
    0, the episode is **terminated**, and ``info["nan_action"]`` is 1. States thus
    stay finite and the bad step is visible to the trainer.

    Returns:
        ``(clean_action, is_bad)`` where ``is_bad`` is a ``[]`` bool.
    """
    finite = jnp.isfinite(action)
    return jnp.where(finite, action, 0.0), ~jnp.all(finite)
