"""Visited transitions of a trained policy and their decrease-condition residuals.

Written for ONE episode and vmapped over episodes and seeds (DESIGN.md §5). An episode
starts and steps exactly as in ``lyajax eval`` (:func:`lyajax.evaluation.episodes.episode_start`
and :func:`~lyajax.evaluation.episodes.perturbed_step` with no disturbance); each step
keeps ``(s, a, c, s', a')`` with ``a'`` the policy's action at the true next state
``s'`` (a fresh sample for a stochastic policy, as the actor loss draws a~', eq. 4-1).
Steps after the episode's end are masked out (``alive``).

The residual of one transition is ``L(s') - L(s) + alpha3 c`` computed by the same
function the agents train with, :func:`lyajax.losses.lyapunov.decrease_condition` (its
actor-critic form; for LPPO the ratio is 1 on the policy's own transitions), applied to a
batch of one transition (its batch mean is then the transition's own value).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax.certify.spec import LyapunovSpec
from lyajax.evaluation import episodes as EP
from lyajax.evaluation import protocols as P
from lyajax.losses import lyapunov as LY


class Steps(NamedTuple):
    """Per-step records of one episode, leading axis ``[T]``.

    Attributes:
        obs: ``[T, obs]`` s.
        action: ``[T, act]`` a = pi(s).
        signal: ``[T]`` the spec's cost of the step (c or b).
        next_obs: ``[T, obs]`` s'.
        next_action: ``[T, act]`` a' = pi(s').
        alive: ``[T]`` bool, the step was taken before the episode ended.
    """

    obs: jax.Array
    action: jax.Array
    signal: jax.Array
    next_obs: jax.Array
    next_action: jax.Array
    alive: jax.Array


def _step(env, params, act, agent_state, state, key, deterministic):
    """One undisturbed step (through ``perturbed_step`` when the env can be perturbed)."""
    if hasattr(env, "disturbance_direction") and "disturbance" in params._fields:
        nxt = EP.perturbed_step(
            env,
            params,
            act,
            agent_state,
            P.make_disturbance(),
            jnp.zeros(()),
            state,
            key,
            deterministic,
        )
        return nxt
    k_act, k_step = jax.random.split(key)
    action, _ = act(k_act, agent_state, state.obs, deterministic)
    return env.step(k_step, state, action, params)


def episode_steps(
    env: Any,
    params: Any,
    act: Any,
    agent_state: Any,
    signal: str,
    key: jax.Array,
    max_steps: int,
    deterministic: bool = True,
) -> Steps:
    """The transitions of one episode (module docstring); pure, vmap at the call site."""
    state, _, k_run = EP.episode_start(env, params, key)

    def body(carry, k):
        st, alive = carry
        k_s, k_next = jax.random.split(k)
        # the same action key as the step uses, so ``action`` is the one taken
        action, _ = act(jax.random.split(k_s)[0], agent_state, st.obs, deterministic)
        nxt = _step(env, params, act, agent_state, st, k_s, deterministic)
        a_next, _ = act(k_next, agent_state, nxt.obs, deterministic)
        rec = Steps(st.obs, action, getattr(nxt, signal), nxt.obs, a_next, alive)
        st = jax.tree.map(lambda a, b: jnp.where(alive, b, a), st, nxt)
        return (st, alive & ~(nxt.terminated | nxt.truncated)), rec

    _, steps = jax.lax.scan(body, (state, jnp.asarray(True)), jax.random.split(k_run, max_steps))
    return steps


def residuals(spec: LyapunovSpec, agent_state: Any, steps: Steps) -> dict:
    """``L(s)``, ``L(s')`` and the residual of every transition (any leading axes).

    Returns:
        dict of arrays shaped like ``steps.signal``: ``lyapunov``, ``lyapunov_next``,
        ``residual``.
    """
    lead = steps.signal.shape
    flat = jax.tree.map(lambda x: x.reshape((-1, *x.shape[len(lead) :])), steps)
    lyap = jax.vmap(lambda o, a: spec.lyapunov(agent_state, o, a))
    l_s = lyap(flat.obs, flat.action)
    l_next = lyap(flat.next_obs, flat.next_action)
    res = decrease_residual(l_next, l_s, flat.signal, spec.alpha3(agent_state))
    out = {"lyapunov": l_s, "lyapunov_next": l_next, "residual": res}
    return {k: v.reshape(lead) for k, v in out.items()}


def decrease_residual(
    lyapunov_next: jax.Array, lyapunov: jax.Array, cost: jax.Array, alpha3: jax.Array
) -> jax.Array:
    """``[N]``, per transition, ``L(s') - L(s) + alpha3 c`` (``LY.decrease_condition``)."""
    one = lambda nxt, cur, c: LY.decrease_condition(nxt[None], cur[None], c[None], alpha3)
    return jax.vmap(one)(lyapunov_next, lyapunov, cost)


def collect(
    env: Any,
    params: Any,
    act: Any,
    spec: LyapunovSpec,
    agent_states: Any,
    keys: jax.Array,
    max_steps: int,
    deterministic: bool = True,
) -> tuple[Steps, dict]:
    """Every seed x episode (pure; jit at the call site).

    Args:
        agent_states: ``[S]`` stacked agent states.
        keys: ``[S, E]`` episode keys.

    Returns:
        ``(Steps [S, E, T, ...], residuals {name: [S, E, T]})``.
    """

    def one_seed(st, ks):
        ep = lambda k: episode_steps(env, params, act, st, spec.signal, k, max_steps, deterministic)
        steps = jax.vmap(ep)(ks)
        return steps, residuals(spec, st, steps)

    return jax.vmap(one_seed)(agent_states, keys)
