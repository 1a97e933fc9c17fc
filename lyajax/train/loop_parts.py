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
from typing import Any

import jax

from lyajax import rollout
from lyajax.train import metrics as M
from lyajax.types import Agent, Trainer

# Per-step means of the three env signals, reported by both loops (lyajax.train.metrics).
STEP_NAMES = (M.STEP_REWARD, M.STEP_COST, M.STEP_SAFETY_COST)


@dataclasses.dataclass(frozen=True)
class LoopSpec:
    """What a trainer closes over: static Python objects, never traced as a pytree.

    Attributes:
        env: an env with the protocol of DESIGN.md §4.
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


def init_agent_and_envs(spec: LoopSpec, key: jax.Array, hp: Any, num_envs: int):
    """Split a seed's key into agent / env / loop keys; init the agent, reset ``num_envs`` envs.

    Args:
        spec: the loop spec.
        key: the seed's PRNG key.
        hp: agent ``Hparams`` or ``None`` (then ``spec.hparams``, then the agent's defaults).
        num_envs: N parallel training envs.

    Returns:
        ``(agent_state, env_state [N], loop_key)``.
    """
    k_agent, k_env, k_loop = jax.random.split(key, 3)
    agent_state = spec.agent.init(k_agent, spec.hparams if hp is None else hp)
    return agent_state, reset_envs(spec, k_env, num_envs), k_loop


def act_envs(spec: LoopSpec, key: jax.Array, agent_state: Any, obs: jax.Array):
    """Stochastic ``agent.act`` for every training env (one key each).

    Args:
        obs: ``[N, obs]`` observations.

    Returns:
        ``(actions [N, act], extras)`` with every extra ``[N, ...]``.
    """
    keys = jax.random.split(key, obs.shape[0])
    return jax.vmap(spec.agent.act, in_axes=(0, None, 0))(keys, agent_state, obs)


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


def iteration_resets(spec: LoopSpec, key: jax.Array):
    """Reset states for one iteration's auto-resets, per ``spec.config.reset_mode``.

    Returns:
        ``(key, fresh)``: with per-iteration resets (:func:`lyajax.rollout.reset_per_step`
        false) ``key`` is split once and ``fresh`` holds ``[num_envs]`` reset states; else
        ``(key, None)`` unchanged and :func:`step_envs` resets on every step.
    """
    if rollout.reset_per_step(spec.env, spec.config.reset_mode):
        return key, None
    key, k_reset = jax.random.split(key)
    return key, reset_envs(spec, k_reset, spec.config.num_envs)


def reset_envs(spec: LoopSpec, key: jax.Array, num_envs: int):
    """``[num_envs]`` fresh reset states (one key each)."""
    keys = jax.random.split(key, num_envs)
    return jax.vmap(spec.env.reset, in_axes=(0, None))(keys, spec.env_params)


def evaluate_agent(
    spec: LoopSpec, key: jax.Array, agent_state: Any, num_episodes: int, max_steps: int
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """The end-of-chunk deterministic evaluation on separate env states.

    Args:
        key: the loop key; one subkey is split off for the evaluation.
        agent_state: the agent state whose deterministic ``act`` is evaluated.
        num_episodes: parallel evaluation episodes.
        max_steps: static evaluation horizon.

    Returns:
        ``(next_loop_key, metrics)`` with the ``eval/...`` scalars of
        :func:`lyajax.rollout.evaluate`.
    """
    key, k_eval = jax.random.split(key)
    policy = lambda k, obs: spec.agent.act(k, agent_state, obs, deterministic=True)[0]
    return key, rollout.evaluate(spec.env, spec.env_params, policy, k_eval, num_episodes, max_steps)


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
