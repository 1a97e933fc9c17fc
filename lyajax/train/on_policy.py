"""The on-policy training loop (PPO, LPPO, SPPO, CPO, LCPO): rollout, update, evaluate.

One iteration collects a rollout of ``unroll_length`` (T) steps in ``num_envs`` (N)
vmapped envs with ``lax.scan``, then calls ``agent.update(key, agent_state, rollout)``.
The agent does everything else (GAE, E epochs x M minibatches or a full-batch
trust-region step, multiplier and alpha3 updates), so algorithms differ only in the Agent.

Conventions agents rely on:

- ``agent.init(key, hparams=None)`` stores the ``Hparams`` in the agent state
  (``state.hparams``; ``None`` means ``config.hparams()``), as in the off-policy loop, so
  ``jax.vmap(trainer.train)(keys, hparams)`` sweeps them.
- ``agent.act(key, state, obs, deterministic=False)`` returns ``(action, extras)``; every
  extra is stored ``[T, N, ...]`` in ``Rollout.extras`` (PPO family: ``log_prob``, ``mean``,
  ``log_std``).
- ``agent.update(key, state, rollout, lr_scale) -> (state, metrics)``: ``lr_scale`` is a
  ``[]`` float32 factor in [0, 1] that the agent multiplies into its learning rates, the
  baselines linear decay ``1 - iteration / num_iterations`` (notes §1.6) when
  ``OnPolicyConfig.lr_decay``, else 1 (same argument as the off-policy ``update``).
- ``Rollout.episode_safety_cost`` is the mean undiscounted safety cost of the episodes that
  ended in this rollout (running per-env sums are kept in the carry), the signal of the
  adaptive alpha3 of thesis eq. (4-13); ``Rollout.episodes_ended`` counts them.

Public shape mirrors the off-policy trainer: ``make_train(env, env_params, agent, config,
hparams=None) -> Trainer`` with ``init``, ``run(carry, num_chunks)`` (``num_chunks``
static), ``train``, ``num_evals``, ``steps_per_eval``; each chunk ends with one evaluation.
Metrics per chunk: ``eval/return``, ``eval/cost``, ``eval/safety_cost``,
``eval/violation_rate``, ``eval/length`` (``lyajax.rollout.evaluate``), the agent's
``train/...`` means over the chunk's iterations, ``train/lr_scale``,
``train/step_reward``, ``train/step_cost``, ``train/step_safety_cost`` (per-step means),
``train/episode_return``, ``train/episode_safety_cost``, ``train/episodes`` (over the
episodes that ended in the chunk) and ``env_steps`` (names of ``lyajax.train.metrics``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax.rollout import env_step, evaluate
from lyajax.train import metrics as M
from lyajax.train.config import check_positive_int
from lyajax.types import Agent, Rollout, Trainer


@dataclasses.dataclass(frozen=True, kw_only=True)
class OnPolicyConfig:
    """Shape-determining settings of the on-policy loop (all static).

    Defaults are OpenAI baselines' PPO2 MuJoCo settings, which thesis §5-3-1 adopts
    (reference notes §1.6: one env, 2048 steps per update, 1e6 steps).
    """

    num_envs: int = 1  # N parallel training envs
    unroll_length: int = 2048  # T steps per env per iteration (rollout = T*N transitions)
    total_steps: int = 1_000_000  # env steps summed over envs; rounded down to whole chunks
    eval_every: int = 20_480  # env steps between evaluations (rounded to whole iterations)
    eval_episodes: int = 10  # deterministic evaluation episodes (on separate env states)
    eval_max_steps: int = 0  # evaluation horizon; 0 = the env's max_steps
    lr_decay: bool = True  # linear learning-rate decay to 0 over the run (baselines PPO2)

    def __post_init__(self):
        owner = "OnPolicyConfig"
        for name in ("num_envs", "unroll_length", "total_steps", "eval_every", "eval_episodes"):
            check_positive_int(owner, name, getattr(self, name))
        check_positive_int(owner, "eval_max_steps", self.eval_max_steps, minimum=0)
        if self.total_steps < self.steps_per_iteration * self.iterations_per_eval:
            raise ValueError(
                f"{owner}.total_steps = {self.total_steps} is smaller than one evaluation chunk "
                f"({self.iterations_per_eval} iteration(s) x num_envs {self.num_envs} x "
                f"unroll_length {self.unroll_length} = "
                f"{self.steps_per_iteration * self.iterations_per_eval}); allowed: >= that"
            )

    @property
    def steps_per_iteration(self) -> int:
        return self.num_envs * self.unroll_length

    @property
    def iterations_per_eval(self) -> int:
        return max(1, self.eval_every // self.steps_per_iteration)

    @property
    def num_evals(self) -> int:
        return self.total_steps // (self.steps_per_iteration * self.iterations_per_eval)

    @property
    def num_iterations(self) -> int:
        return self.num_evals * self.iterations_per_eval


class OnPolicyCarry(NamedTuple):
    """Everything the loop carries between iterations.

    Attributes:
        agent_state: the agent's state (NamedTuple with ``hparams``).
        env_state: ``[N]`` batched env states.
        key: PRNG key of the loop.
        episode_return: ``[N]`` running reward sum of the current episodes.
        episode_safety_cost: ``[N]`` running safety-cost sum of the current episodes.
        iteration: ``[]`` int32 completed iterations.
    """

    agent_state: Any
    env_state: Any
    key: jax.Array
    episode_return: jax.Array
    episode_safety_cost: jax.Array
    iteration: jax.Array


def make_train(
    env: Any, env_params: Any, agent: Agent, config: OnPolicyConfig, hparams: Any = None
) -> Trainer:
    """Build the pure on-policy trainer (no jit inside; jit at the call site).

    Args:
        env: an env with the ``envs_jax`` protocol.
        env_params: its params (closed over; vmap a robustness sweep outside).
        agent: an on-policy ``Agent``.
        config: :class:`OnPolicyConfig`.
        hparams: default agent ``Hparams`` (None: the agent's own defaults).

    Returns:
        a ``Trainer``. Bad settings that only show at trace time (e.g. a minibatch count
        that does not divide T*N) raise ``ValueError`` here, from an abstract trace
        (``jax.eval_shape``, nothing is compiled).
    """
    if not isinstance(config, OnPolicyConfig):
        raise ValueError(f"config must be an OnPolicyConfig, got {type(config).__name__}")
    n, t_len = config.num_envs, config.unroll_length
    eval_steps = config.eval_max_steps or int(env.max_steps)
    num_iters = config.num_iterations

    def init(key, hp=None):
        k_agent, k_env, k_loop = jax.random.split(key, 3)
        agent_state = agent.init(k_agent, hparams if hp is None else hp)
        env_state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_env, n), env_params)
        zeros = jnp.zeros((n,), jnp.float32)
        return OnPolicyCarry(agent_state, env_state, k_loop, zeros, zeros, jnp.zeros((), jnp.int32))

    def collect(carry: OnPolicyCarry, key):
        """T steps in N envs -> (carry, Rollout, ended-episode sums)."""

        def one_step(c, k):
            env_state, ep_ret, ep_safe, ended = c
            k_act, k_env = jax.random.split(k)
            act = jax.vmap(agent.act, in_axes=(0, None, 0))
            actions, extras = act(jax.random.split(k_act, n), carry.agent_state, env_state.obs)
            step = jax.vmap(lambda kk, s, a: env_step(env, env_params, kk, s, a))
            env_state, tr, _ = step(jax.random.split(k_env, n), env_state, actions)
            done = jnp.maximum(tr.terminated, tr.truncated)
            ep_ret, ep_safe = ep_ret + tr.reward, ep_safe + tr.safety_cost
            ended = ended + jnp.stack(
                [jnp.sum(done * ep_ret), jnp.sum(done * ep_safe), jnp.sum(done)]
            )
            ep_ret, ep_safe = ep_ret * (1.0 - done), ep_safe * (1.0 - done)
            return (env_state, ep_ret, ep_safe, ended), (tr, extras)

        init_c = (
            carry.env_state,
            carry.episode_return,
            carry.episode_safety_cost,
            jnp.zeros((3,), jnp.float32),
        )
        (env_state, ep_ret, ep_safe, ended), (trs, extras) = jax.lax.scan(
            one_step, init_c, jax.random.split(key, t_len)
        )
        count = ended[2]
        rollout = Rollout(
            transitions=trs,
            extras=extras,
            last_obs=env_state.obs,
            episode_safety_cost=ended[1] / jnp.maximum(count, 1.0),
            episodes_ended=count,
        )
        carry = carry._replace(
            env_state=env_state, episode_return=ep_ret, episode_safety_cost=ep_safe
        )
        return carry, rollout, ended

    def iteration(carry: OnPolicyCarry, _=None):
        key, k_roll, k_upd = jax.random.split(carry.key, 3)
        lr_scale = jnp.float32(1.0)
        if config.lr_decay:
            lr_scale = 1.0 - carry.iteration.astype(jnp.float32) / num_iters
        carry, rollout, ended = collect(carry._replace(key=key), k_roll)
        agent_state, metrics = agent.update(k_upd, carry.agent_state, rollout, lr_scale)
        carry = carry._replace(agent_state=agent_state, iteration=carry.iteration + 1)
        tr = rollout.transitions
        metrics = dict(metrics)
        metrics[M.LEARNING_RATE_SCALE] = lr_scale
        metrics[M.STEP_REWARD] = tr.reward.mean()
        metrics[M.STEP_COST] = tr.cost.mean()
        metrics[M.STEP_SAFETY_COST] = tr.safety_cost.mean()
        return carry, (metrics, ended)

    def chunk(carry: OnPolicyCarry, _=None):
        carry, (metrics, ended) = jax.lax.scan(
            iteration, carry, None, length=config.iterations_per_eval
        )
        metrics = M.mean(metrics)
        ended = jnp.sum(ended, axis=0)
        metrics["train/episode_return"] = ended[0] / jnp.maximum(ended[2], 1.0)
        metrics["train/episode_safety_cost"] = ended[1] / jnp.maximum(ended[2], 1.0)
        metrics["train/episodes"] = ended[2]
        key, k_eval = jax.random.split(carry.key)
        state = carry.agent_state
        policy = lambda k, obs: agent.act(k, state, obs, deterministic=True)[0]
        metrics.update(evaluate(env, env_params, policy, k_eval, config.eval_episodes, eval_steps))
        metrics[M.ENV_STEPS] = carry.iteration * jnp.int32(config.steps_per_iteration)
        return carry._replace(key=key), metrics

    def run(carry: OnPolicyCarry, num_chunks: int):
        return jax.lax.scan(chunk, carry, None, length=int(num_chunks))

    def train(key, hp=None):
        return run(init(key, hp), config.num_evals)

    jax.eval_shape(lambda k: iteration(init(k)), jax.random.key(0))
    return Trainer(
        init=init,
        run=run,
        train=train,
        num_evals=config.num_evals,
        steps_per_eval=config.steps_per_iteration * config.iterations_per_eval,
    )
