"""On-device replay buffers as ``(init, add, sample)`` pure functions (DESIGN.md §3).

Two buffers, both fixed-size pytrees that live in the trainer's scan carry and never
talk to the host:

- :class:`ReplayState`, the main buffer D. It is **time-major**: leaves have shape
  ``[rows, num_envs, ...]`` and row ``t`` holds the transitions of all parallel envs at
  one collection step. That layout keeps each env's trajectory contiguous, which is what
  LAC's ``horizon`` Lyapunov target (notes §1.2: the sum of the next N costs, the last
  cost repeated past the episode end) needs: :func:`replay_sample` can sum future costs
  without any per-episode bookkeeping. Capacity is ``rows * num_envs`` transitions; the
  oldest row is overwritten when full (a ring buffer).
- :class:`EdgeState`, the edge buffer D_c of LSAC/LDDPG (thesis §4-1, Algorithm 1/3):
  a flat ring buffer ``[capacity, ...]`` that only receives the transitions selected by a
  mask (the trainer uses ``safety_cost > 0``, the rule of the original code, notes §1.4).

Sampling is uniform **with replacement** (as the GLC ring buffers, notes §1.0 "Replay
buffers"; HAN's ``Pool`` samples without replacement within a batch - not reproduced,
the difference is negligible for batch 256 out of >= 1000 transitions).

All functions act on a single buffer; vmap them over seeds at the call site.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from lyajax.types import Transition


class ReplayState(NamedTuple):
    """Time-major ring buffer.

    Attributes:
        data: ``Transition`` with leaves ``[rows, num_envs, ...]``.
        ptr: ``[]`` int32, the row written next.
        rows: ``[]`` int32, number of filled rows (<= capacity rows).
    """

    data: Transition
    ptr: jax.Array
    rows: jax.Array


class EdgeState(NamedTuple):
    """Flat ring buffer for the edge set D_c.

    Attributes:
        data: ``Transition`` with leaves ``[capacity, ...]``.
        ptr: ``[]`` int32, the slot written next.
        size: ``[]`` int32, number of filled slots (<= capacity).
    """

    data: Transition
    ptr: jax.Array
    size: jax.Array


def _zeros_like_example(example: Transition, lead: tuple[int, ...]) -> Transition:
    return jax.tree.map(lambda x: jnp.zeros(lead + jnp.shape(x), jnp.asarray(x).dtype), example)


# --- main buffer --------------------------------------------------------------------


def replay_init(example: Transition, rows: int, num_envs: int) -> ReplayState:
    """An empty buffer of ``rows * num_envs`` transitions.

    Args:
        example: one transition (no leading axes) giving leaf shapes and dtypes.
        rows: static number of time rows (capacity per env).
        num_envs: static number of parallel envs (columns).
    """
    if rows < 1 or num_envs < 1:
        raise ValueError(f"replay_init: rows = {rows} and num_envs = {num_envs} must be >= 1")
    zero = jnp.zeros((), jnp.int32)
    return ReplayState(_zeros_like_example(example, (rows, num_envs)), zero, zero)


def replay_add(state: ReplayState, batch: Transition) -> ReplayState:
    """Write one row: ``batch`` has leaves ``[num_envs, ...]`` (one step of every env)."""
    cap = state.data.obs.shape[0]
    data = jax.tree.map(
        lambda buf, x: jax.lax.dynamic_update_index_in_dim(buf, x.astype(buf.dtype), state.ptr, 0),
        state.data,
        batch,
    )
    return ReplayState(data, (state.ptr + 1) % cap, jnp.minimum(state.rows + 1, cap))


def replay_size(state: ReplayState) -> jax.Array:
    """``[]`` int32 number of stored transitions."""
    return state.rows * state.data.obs.shape[1]


def replay_sample(
    key: jax.Array, state: ReplayState, batch_size: int, horizon: int = 0
) -> tuple[Transition, jax.Array | None]:
    """Uniform sample with replacement.

    Args:
        key: PRNG key.
        state: the buffer.
        batch_size: static batch size B.
        horizon: static N >= 1 to also return the N-step cost sums (notes §1.2), 0 for
            none. With N > 1 only rows at least N-1 steps old are sampled, so every future
            cost of the window is already stored.

    Returns:
        ``(batch, horizon_cost)``: ``Transition`` with leaves ``[B, ...]`` and, if
        ``horizon > 0``, ``[B]`` float32 sums ``sum_{k<N} c_{t+k}`` where costs after the
        end of the episode (``terminated`` or ``truncated`` at step t+j) repeat c_{t+j};
        otherwise ``None``. An empty buffer returns zeros (callers gate on readiness).
    """
    cap, num_envs = state.data.obs.shape[:2]
    lag = max(horizon - 1, 0)
    valid = jnp.maximum(state.rows - lag, 1)
    oldest = (state.ptr - state.rows) % cap
    k_row, k_env = jax.random.split(key)
    offset = jax.random.randint(k_row, (batch_size,), 0, valid)
    row = (oldest + offset) % cap
    col = jax.random.randint(k_env, (batch_size,), 0, num_envs)
    batch = jax.tree.map(lambda x: x[row, col], state.data)
    if horizon <= 0:
        return batch, None
    return batch, _horizon_cost(state.data, row, col, horizon)


def _horizon_cost(data: Transition, row: jax.Array, col: jax.Array, horizon: int) -> jax.Array:
    """Sum of the next ``horizon`` costs within the episode, last cost repeated (notes §1.2)."""
    cap = data.obs.shape[0]
    done = jnp.maximum(data.terminated, data.truncated)
    total = jnp.zeros(row.shape, jnp.float32)
    last = jnp.zeros(row.shape, jnp.float32)
    alive = jnp.ones(row.shape, bool)
    for k in range(horizon):  # static and small (N = 5 in the LAC paper table)
        r = (row + k) % cap
        c = jnp.where(alive, data.cost[r, col], last)
        total = total + c
        last = c
        alive = alive & (done[r, col] == 0)
    return total


# --- edge buffer --------------------------------------------------------------------


def edge_init(example: Transition, capacity: int) -> EdgeState:
    """An empty edge buffer of ``capacity`` transitions."""
    if capacity < 1:
        raise ValueError(f"edge_init: capacity = {capacity} must be >= 1")
    zero = jnp.zeros((), jnp.int32)
    return EdgeState(_zeros_like_example(example, (capacity,)), zero, zero)


def edge_add(state: EdgeState, batch: Transition, mask: jax.Array) -> EdgeState:
    """Append the transitions of ``batch`` (leaves ``[n, ...]``) where ``mask`` ``[n]`` is true.

    Selected transitions go to consecutive slots in batch order; unselected ones are
    dropped (scatter with ``mode="drop"`` to an out-of-range slot). Requires
    ``n <= capacity`` (checked by the trainer's config).
    """
    cap = state.data.obs.shape[0]
    mask = mask.astype(bool)
    rank = jnp.cumsum(mask.astype(jnp.int32)) - 1
    slot = jnp.where(mask, (state.ptr + rank) % cap, cap)
    data = jax.tree.map(
        lambda buf, x: buf.at[slot].set(x.astype(buf.dtype), mode="drop"), state.data, batch
    )
    n_new = jnp.sum(mask.astype(jnp.int32))
    return EdgeState(data, (state.ptr + n_new) % cap, jnp.minimum(state.size + n_new, cap))


def edge_sample(key: jax.Array, state: EdgeState, batch_size: int) -> Transition:
    """Uniform sample with replacement of ``batch_size`` stored transitions (zeros if empty)."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(state.size, 1))
    return jax.tree.map(lambda x: x[idx], state.data)
