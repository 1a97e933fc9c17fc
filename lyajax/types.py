"""Shared aliases, the Transition record and the Agent protocol (DESIGN.md §4)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax

PRNGKey = jax.Array
Params = Any
Metrics = dict[str, jax.Array]


class Transition(NamedTuple):
    """One environment transition (leading batch/time axes added by callers).

    Attributes:
        obs: ``[obs]`` observation s_t.
        action: ``[act]`` normalised action in [-1, 1] (what the policy emitted).
        reward: ``[]`` r(s_t, a_t).
        cost: ``[]`` c(s_t, a_t).
        safety_cost: ``[]`` b(s_t, a_t).
        next_obs: ``[obs]`` the TRUE next observation s_{t+1} (before any auto-reset).
        terminated: ``[]`` float32 1.0 at a true terminal (no bootstrap).
        truncated: ``[]`` float32 1.0 at a time-limit cut (bootstrap through it).
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    cost: jax.Array
    safety_cost: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    truncated: jax.Array


class Agent(NamedTuple):
    """An algorithm as three pure functions.

    - ``init(key) -> AgentState``
    - ``act(key, state, obs, deterministic=False) -> (action, extras)`` for ONE obs
    - ``update(key, state, batch) -> (state, metrics)``
    """

    init: Callable
    act: Callable
    update: Callable


class Trainer(NamedTuple):
    """What ``make_train`` returns, besides being callable as ``train(key)``.

    - ``init(key) -> carry``: everything the loop carries (agent, envs, buffer, keys).
    - ``run(carry, num_chunks) -> (carry, metrics)`` where ``num_chunks`` is static
      and each chunk ends with one evaluation; ``metrics`` leaves are ``[num_chunks]``.
    - ``train(key) -> (carry, metrics)`` = ``run(init(key), num_evals)``.
    - ``num_evals``: evaluations (chunks) in a full run; ``steps_per_eval``: env steps
      (summed over the parallel training envs) per chunk.
    """

    init: Callable
    run: Callable
    train: Callable
    num_evals: int
    steps_per_eval: int

    def __call__(self, key: PRNGKey):
        return self.train(key)


class OffPolicyBatch(NamedTuple):
    """What the off-policy trainer hands to ``agent.update``.

    Attributes:
        main: ``Transition`` with leading axis ``[batch]`` from the replay buffer.
        edge: ``Transition`` ``[edge_batch]`` from the edge buffer D_c (LSAC, LDDPG);
            for agents that do not use it, a same-shaped dummy (``edge_ready`` false).
        edge_ready: ``[]`` bool, true once D_c holds more than ``edge_min_size``
            transitions (thesis §4-1-2: lambda is held at 0 until then).
        horizon_cost: ``[batch]`` sums of the next N costs of ``main`` (LAC's ``horizon``
            Lyapunov, notes §1.2) when the trainer's ``horizon > 0``, else ``None``.
    """

    main: Transition
    edge: Transition
    edge_ready: jax.Array
    horizon_cost: Any = None


class Rollout(NamedTuple):
    """What the on-policy trainer hands to ``agent.update``.

    Attributes:
        transitions: ``Transition`` with leading axes ``[T, N]``.
        extras: dict of ``[T, N, ...]`` arrays returned by ``act`` (e.g. log_prob,
            mean, log_std, value) at collection time.
        last_obs: ``[N, obs]`` observation after the last step (for bootstrapping).
        episode_safety_cost: ``[]`` mean undiscounted safety cost of the episodes
            that ended in this rollout (0 if none ended) - the signal of the adaptive
            alpha3 rule, thesis eq. (4-13).
        episodes_ended: ``[]`` float32 number of episodes that ended in the rollout.
    """

    transitions: Transition
    extras: dict
    last_obs: jax.Array
    episode_safety_cost: jax.Array
    episodes_ended: jax.Array
