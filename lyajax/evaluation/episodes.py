"""One evaluation episode with per-episode records, and the grid over conditions x seeds x episodes.

Written for ONE episode and vmapped (DESIGN.md: write for one example). Every episode
runs a fixed-length ``lax.scan`` of the env's horizon; steps after the episode's end
are masked out and the final state is frozen, exactly as in the training loops'
evaluation (:func:`lyajax.rollout.evaluate`). The episode's key fixes its start state,
its sinusoid phase and every action/env noise, and the same ``[seed, episode]`` keys
are used for every condition, so two forces are compared on the same episodes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax.evaluation.protocols import Disturbance, disturbance_at

#: Safety cost at or below which a state counts as inside the safe set (recovery
#: records; the thesis-era ``safety_eval`` used the same 1e-4 on the final step).
SAFE_TOL = 1e-4


class EpisodeRecord(NamedTuple):
    """Totals and events of one episode (float32 scalars unless noted).

    Attributes:
        ret: sum of rewards.
        cost: sum of task costs.
        safety_cost: sum of safety costs.
        length: steps taken (the horizon unless the episode terminated).
        terminated: 1 if the env itself ended the episode before the horizon (death:
            CartPole's |theta| or |x| beyond its thresholds), 0 if it ran to the time limit.
        violated: 1 if any step had ``info["violation"]`` (or a positive safety cost).
        diverged: 1 if the env flagged diverging physics (``info["diverged"]`` or
            ``info["nan_state"]``) at any step.
        peak_obs: ``[obs]`` max |observation| over the episode, start state included
            (so one rollout answers a tighter threshold than the env's, e.g. 20 deg).
        entry_step: first step (1-based) whose safety cost is <= :data:`SAFE_TOL`;
            ``length + 1`` if there is none (recovery protocol).
        exits: 1 if the safety cost rose above :data:`SAFE_TOL` again after the entry.
        final_safety_cost: the safety cost of the last step taken.
    """

    ret: jax.Array
    cost: jax.Array
    safety_cost: jax.Array
    length: jax.Array
    terminated: jax.Array
    violated: jax.Array
    diverged: jax.Array
    peak_obs: jax.Array
    entry_step: jax.Array
    exits: jax.Array
    final_safety_cost: jax.Array


def _flag(info: dict, nxt) -> tuple[jax.Array, jax.Array]:
    viol = info["violation"] if "violation" in info else (nxt.safety_cost > 0)
    div = jnp.zeros((), jnp.float32)
    for name in ("diverged", "nan_state"):
        if name in info:
            div = jnp.maximum(div, jnp.asarray(info[name], jnp.float32))
    return (jnp.asarray(viol) > 0).astype(jnp.float32), div


def _update(rec: EpisodeRecord, nxt, alive: jax.Array, t: jax.Array) -> EpisodeRecord:
    m = alive.astype(jnp.float32)
    viol, div = _flag(nxt.info, nxt)
    safe = nxt.safety_cost <= SAFE_TOL
    entered = rec.entry_step <= t  # an earlier step was safe
    first_entry = alive & safe & ~entered
    return EpisodeRecord(
        ret=rec.ret + m * nxt.reward,
        cost=rec.cost + m * nxt.cost,
        safety_cost=rec.safety_cost + m * nxt.safety_cost,
        length=rec.length + m,
        terminated=jnp.maximum(rec.terminated, m * nxt.terminated.astype(jnp.float32)),
        violated=jnp.maximum(rec.violated, m * viol),
        diverged=jnp.maximum(rec.diverged, m * div),
        peak_obs=jnp.where(alive, jnp.maximum(rec.peak_obs, jnp.abs(nxt.obs)), rec.peak_obs),
        entry_step=jnp.where(first_entry, t.astype(jnp.float32), rec.entry_step),
        exits=jnp.maximum(rec.exits, (alive & entered & ~safe).astype(jnp.float32)),
        final_safety_cost=jnp.where(alive, nxt.safety_cost, rec.final_safety_cost),
    )


def episode_start(env: Any, params: Any, key: jax.Array):
    """``(start state, sinusoid phase ~ U(0, pi), key of the steps)`` of an episode's key."""
    k_reset, k_phase, k_run = jax.random.split(key, 3)
    phase = jax.random.uniform(k_phase, (), minval=0.0, maxval=jnp.pi)
    return env.reset(k_reset, params), phase, k_run


def perturbed_step(
    env: Any,
    params: Any,
    act: Callable,
    agent_state: Any,
    disturbance: Disturbance,
    phase: jax.Array,
    state: Any,
    key: jax.Array,
    deterministic: bool = True,
):
    """One env step of the policy with this step's disturbance in ``params.disturbance``."""
    k_act, k_step = jax.random.split(key)
    action, _ = act(k_act, agent_state, state.obs, deterministic)
    direction = env.disturbance_direction(state, action)
    d = disturbance_at(disturbance, state.t, direction, phase, params.disturbance)
    return env.step(k_step, state, action, params._replace(disturbance=d))


def run_episode(
    env: Any,
    params: Any,
    act: Callable,
    agent_state: Any,
    disturbance: Disturbance,
    key: jax.Array,
    max_steps: int,
    deterministic: bool = True,
) -> EpisodeRecord:
    """One episode of ``act`` on ``env`` under ``disturbance``.

    Args:
        env: an env with the protocol (``reset``, ``step``, ``disturbance_direction``
            when the disturbance is not zero) and a ``disturbance`` params field.
        params: the env params of this condition.
        act: ``act(key, agent_state, obs, deterministic) -> (action, extras)``.
        agent_state: one seed's agent state.
        disturbance: one (unstacked) :class:`Disturbance`.
        key: the episode's key.
        max_steps: static scan length (the env's horizon).
        deterministic: evaluate the policy's mode (True) or sample from it.
    """
    state, phase, k_run = episode_start(env, params, key)

    def body(carry, xs):
        st, alive, rec = carry
        k, t = xs
        nxt = perturbed_step(
            env, params, act, agent_state, disturbance, phase, st, k, deterministic
        )
        rec = _update(rec, nxt, alive, t)
        st = jax.tree.map(lambda a, b: jnp.where(alive, b, a), st, nxt)
        return (st, alive & ~(nxt.terminated | nxt.truncated), rec), None

    zero = jnp.zeros((), jnp.float32)
    rec = EpisodeRecord(
        zero,
        zero,
        zero,
        zero,
        zero,
        zero,
        zero,
        jnp.abs(state.obs),
        jnp.float32(max_steps + 1),
        zero,
        zero,
    )
    steps = jnp.arange(1, max_steps + 1, dtype=jnp.int32)
    xs = (jax.random.split(k_run, max_steps), steps)
    (_, _, rec), _ = jax.lax.scan(body, (state, jnp.asarray(True), rec), xs)
    # an episode that never entered the safe set: entry "after" its last step
    return rec._replace(entry_step=jnp.minimum(rec.entry_step, rec.length + 1))


def evaluate_grid(
    env: Any,
    act: Callable,
    disturbances: Disturbance,
    params: Any,
    agent_states: Any,
    keys: jax.Array,
    max_steps: int,
    deterministic: bool = True,
) -> EpisodeRecord:
    """Every condition x seed x episode in one program (pure; jit at the call site).

    Args:
        disturbances: ``[C]`` stacked disturbances.
        params: ``[C]`` stacked env params (one per condition).
        agent_states: ``[S]`` stacked agent states (one per seed).
        keys: ``[S, E]`` episode keys, shared by all conditions.

    Returns:
        An :class:`EpisodeRecord` with leading axes ``[C, S, E]``.
    """

    def one(dist, p, state, key):
        return run_episode(env, p, act, state, dist, key, max_steps, deterministic)

    over_episodes = jax.vmap(one, in_axes=(None, None, None, 0))
    over_seeds = jax.vmap(over_episodes, in_axes=(None, None, 0, 0))
    over_conditions = jax.vmap(over_seeds, in_axes=(0, 0, None, None))
    return over_conditions(disturbances, params, agent_states, keys)
