"""Pieces both training loops share (off-policy and on-policy, DESIGN.md §4).

Each trainer's ``make_train`` builds a :class:`LoopSpec` (what the loop closes over) and
composes module-level step functions with it; what both loops do the same way lives
here: the seed's initial split and env reset, the vmapped act and env step over the
training envs, the per-chunk deterministic evaluation, the per-step signal metrics and
the chunked :class:`lyajax.types.Trainer` built from ``init`` and one chunk body.

Nothing here is jitted; the trainers stay pure and jit happens at the call site.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax import rollout
from lyajax.train import trace_once
from lyajax.types import Agent, Trainer

# Per-step means of the three env signals, reported by both loops (lyajax.train.metrics).
STEP_NAMES = (M.STEP_REWARD, M.STEP_COST, M.STEP_SAFETY_COST)


@dataclasses.dataclass(frozen=True)
class LoopSpec:
    """What a trainer closes over: static Python objects, never traced as a pytree.

    Attributes:
        env: an env with the protocol of DESIGN.md §4 (stored wrapped in
            :class:`lyajax.train.trace_once.TraceOnce`).
        env_params: its params (training and evaluation envs).
        agent: the :class:`lyajax.types.Agent`.
        config: the loop's static config (``OffPolicyConfig`` / ``OnPolicyConfig``).
        hparams: default agent ``Hparams`` when ``init`` gets none (``None``: the agent's).
    """

    env: Any
    env_params: Any
    agent: Agent
    config: Any
    hparams: Any = None

    def __post_init__(self):
        # every trainer steps the env through TraceOnce, so each call site of step / reset
        # in the program reuses one trace
        object.__setattr__(self, "env", trace_once.trace_once(self.env))


def init_agent_and_envs(spec: LoopSpec, key: jax.Array, hp: Any, num_envs: int):
    """Split a seed's key into agent / env / loop keys; init the agent and the env states.

    Args:
        spec: the loop spec.
        key: the seed's PRNG key.
        hp: agent ``Hparams`` or ``None`` (then ``spec.hparams``, then the agent's defaults).
        num_envs: N parallel training envs.

    Returns:
        ``(agent_state, env_state [N], eval_start, loop_key)``. With resets per step
        ``env_state`` are N reset states and ``eval_start`` is ``None``. With resets per
        iteration (:func:`iteration_resets`) both are zero placeholders of the right shapes
        (``eval_start`` ``[eval_episodes]``), replaced by :func:`use_starts` at the first
        iteration, so the program holds one copy of ``env.reset`` instead of three (an MJX
        reset is a physics forward pass, and each copy is compiled separately).
    """
    k_agent, k_env, k_loop = jax.random.split(key, 3)
    agent_state = spec.agent.init(k_agent, spec.hparams if hp is None else hp)
    if rollout.reset_per_step(spec.env, spec.config.reset_mode):
        return agent_state, reset_envs(spec, k_env, num_envs), None, k_loop
    env_state, eval_start = placeholder_states(spec, num_envs, spec.config.eval_episodes)
    return agent_state, env_state, eval_start, k_loop


def placeholder_states(spec: LoopSpec, *sizes: int) -> tuple:
    """All-zero ``[size]`` env states per size, shaped like ``env.reset``'s (one abstract trace)."""
    shapes = jax.eval_shape(lambda k: spec.env.reset(k, spec.env_params), jax.random.key(0))
    return tuple(
        jax.tree.map(lambda s: jnp.zeros((size, *s.shape), s.dtype), shapes) for size in sizes
    )


def act_envs(
    spec: LoopSpec, key: jax.Array, agent_state: Any, obs: jax.Array, deterministic: bool = False
):
    """``agent.act`` for every training env (one key each); stochastic unless ``deterministic``.

    Args:
        obs: ``[N, obs]`` observations.

    Returns:
        ``(actions [N, act], extras)`` with every extra ``[N, ...]``.
    """
    keys = jax.random.split(key, obs.shape[0])
    act = lambda k, o: spec.agent.act(k, agent_state, o, deterministic)
    return jax.vmap(act)(keys, obs)


def step_envs(spec: LoopSpec, key: jax.Array, env_state: Any, actions: jax.Array, fresh=None):
    """:func:`lyajax.rollout.env_step` (auto-reset) for every training env.

    Args:
        env_state: ``[N]`` batched env states.
        actions: ``[N, act]`` normalised actions.
        fresh: ``[N]`` reset states to restart ended episodes from, or ``None`` (a new
            ``env.reset`` per step).

    Returns:
        ``(env_state [N], transitions [N], stepped [N])`` as ``env_step`` returns them.
    """
    keys = jax.random.split(key, actions.shape[0])
    step = lambda k, s, a, f: rollout.env_step(spec.env, spec.env_params, k, s, a, f)
    return jax.vmap(step)(keys, env_state, actions, fresh)  # None is an empty pytree


class IterationStarts(NamedTuple):
    """One iteration's reset states when resets are drawn per iteration (one vmapped reset).

    Attributes:
        first: ``[N]`` start states of the training envs, used at the loop's first iteration.
        restart: ``[N]`` starts of the episodes that end in this iteration (env i from i).
        eval: ``[eval_episodes]`` start states of the next evaluation.
    """

    first: Any
    restart: Any
    eval: Any


def iteration_resets(spec: LoopSpec, key: jax.Array):
    """Reset states for one iteration, per ``spec.config.reset_mode``.

    Returns:
        ``(key, starts)``: with per-iteration resets (:func:`lyajax.rollout.reset_per_step`
        false) ``key`` is split once and ``starts`` is an :class:`IterationStarts` drawn
        by ONE vmapped ``env.reset`` over ``2 N + eval_episodes`` keys (the extra N + E
        resets cost ~1/(T * frame_skip) of the iteration's physics); else ``(key, None)``
        unchanged and :func:`step_envs` resets on every step.
    """
    if rollout.reset_per_step(spec.env, spec.config.reset_mode):
        return key, None
    key, k_reset = jax.random.split(key)
    n, e = spec.config.num_envs, spec.config.eval_episodes
    states = reset_envs(spec, k_reset, 2 * n + e)
    part = lambda lo, hi: jax.tree.map(lambda x: x[lo:hi], states)
    return key, IterationStarts(part(0, n), part(n, 2 * n), part(2 * n, 2 * n + e))


def use_starts(starts: IterationStarts | None, first: jax.Array, env_state: Any, eval_start: Any):
    """Apply :func:`iteration_resets`' draw at the start of an iteration.

    Args:
        starts: the iteration's :class:`IterationStarts`, or ``None`` (resets per step).
        first: ``[]`` bool, this is the loop's first iteration (the carried env states
            are :func:`init_agent_and_envs`' placeholders).
        env_state: ``[N]`` carried env states.
        eval_start: carried evaluation start states (or ``None``).

    Returns:
        ``(env_state, fresh, eval_start)``: ``fresh`` (``[N]`` restart states or ``None``)
        goes to :func:`step_envs`, ``eval_start`` to :func:`evaluate_agent` via the carry.
    """
    if starts is None:
        return env_state, None, eval_start
    env_state = jax.tree.map(lambda a, b: jnp.where(first, a, b), starts.first, env_state)
    return env_state, starts.restart, starts.eval


def reset_envs(spec: LoopSpec, key: jax.Array, num_envs: int):
    """``[num_envs]`` fresh reset states (one key each)."""
    keys = jax.random.split(key, num_envs)
    return jax.vmap(spec.env.reset, in_axes=(0, None))(keys, spec.env_params)


def evaluate_agent(
    spec: LoopSpec,
    key: jax.Array,
    agent_state: Any,
    num_episodes: int,
    max_steps: int,
    states: Any = None,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """The end-of-chunk deterministic evaluation on separate env states.

    Args:
        key: the loop key; one subkey is split off for the evaluation.
        agent_state: the agent state whose deterministic ``act`` is evaluated.
        num_episodes: parallel evaluation episodes.
        max_steps: static evaluation horizon.
        states: ``[num_episodes]`` start states (the carried ``eval_start`` of
            :func:`use_starts`), or ``None`` to reset them here.

    Returns:
        ``(next_loop_key, metrics)`` with the ``eval/...`` scalars of
        :func:`lyajax.rollout.evaluate`.
    """
    key, k_eval = jax.random.split(key)
    policy = lambda k, obs: spec.agent.act(k, agent_state, obs, deterministic=True)[0]
    return key, rollout.evaluate(
        spec.env, spec.env_params, policy, k_eval, num_episodes, max_steps, states
    )


def diverged_count(stepped: Any) -> jax.Array | None:
    """``[]`` float32 number of ``[N]`` stepped envs with ``info["diverged"]`` set, or ``None``
    for envs that do not report it (a static, trace-time decision: info keys are fixed)."""
    if "diverged" not in stepped.info:
        return None
    return jnp.sum(stepped.info["diverged"] > 0).astype(jnp.float32)


def step_metrics(reward: jax.Array, cost: jax.Array, safety_cost: jax.Array) -> dict:
    """The per-step signal means under their stable names (:data:`STEP_NAMES`)."""
    return dict(zip(STEP_NAMES, (reward, cost, safety_cost)))


def make_trainer(init: Callable, chunk: Callable, num_evals: int, steps_per_eval: int) -> Trainer:
    """The chunked :class:`lyajax.types.Trainer` from ``init`` and one chunk body.

    Args:
        init: ``init(key, hp=None) -> carry``.
        chunk: ``chunk(carry, _) -> (carry, metrics)``, one evaluation chunk (a scan body).
        num_evals: chunks in a full run.
        steps_per_eval: env steps (summed over envs) per chunk.

    Returns:
        ``Trainer`` whose ``run(carry, num_chunks)`` scans ``chunk`` a static number of
        times and whose ``train(key, hp=None)`` is ``run(init(key, hp), num_evals)``, so
        both forms give the same result for the same key.
    """

    def run(carry: Any, num_chunks: int):
        return jax.lax.scan(chunk, carry, None, length=int(num_chunks))

    def train(key: jax.Array, hp: Any = None):
        return run(init(key, hp), num_evals)

    return Trainer(
        init=init, run=run, train=train, num_evals=num_evals, steps_per_eval=steps_per_eval
    )
