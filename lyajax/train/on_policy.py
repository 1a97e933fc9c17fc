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
episodes that ended in the chunk), ``env_steps`` (names of ``lyajax.train.metrics``) and, for
envs that report ``info["diverged"]`` (the MJX tasks), ``train/diverged`` (diverged env steps
in the chunk, summed over envs) and ``eval/diverged``.

Env/agent checks at build time (:func:`check_agent_env`, from abstract traces): a float
action for a ``Discrete(n)`` action space (a Gaussian policy on ``pong``), an integer action
for a continuous env, a categorical policy whose logits do not number the env's ``n``
actions, and an agent with a Lagrange multiplier (LPPO, SPPO, CPO, LCPO) on an env that
declares ``has_safety_cost = False`` (``pong``: its safety cost is identically 0) raise a
``ValueError`` naming the fix. Evaluation horizon: ``eval_max_steps``, else the env's
optional ``eval_horizon`` (``pong``: 27 000 agent steps, the ALE's 108 000-frame episode
cap; its ``max_steps`` of 10^6 would be a 10^6-step evaluation scan), else ``max_steps``.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax import rollout as rollout_lib
from lyajax.rollout import eval_horizon
from lyajax.train import loop_parts
from lyajax.train.loop_parts import LoopSpec
from lyajax.types import Agent, Rollout, Trainer
from lyajax.validation import check_choice, check_positive_int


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
    # auto-reset: "per_step" (env.reset on every step, exact), "per_iteration" (one reset
    # state per env per iteration, drawn before the unroll; an episode that ends restarts
    # from it -- twice in one unroll means the same start twice), or "auto" = per_iteration
    # for envs with ``costly_reset`` (MJX, brax: a reset is a physics forward pass, +~20 %
    # per step), per_step otherwise (lyajax.rollout.reset_per_step). The same draw gives
    # the first states and the evaluation's starts (loop_parts.iteration_resets).
    reset_mode: str = "auto"

    def __post_init__(self):
        owner = "OnPolicyConfig"
        for name in ("num_envs", "unroll_length", "total_steps", "eval_every", "eval_episodes"):
            check_positive_int(owner, name, getattr(self, name))
        check_positive_int(owner, "eval_max_steps", self.eval_max_steps, minimum=0)
        check_choice(owner, "reset_mode", self.reset_mode, rollout_lib.RESET_MODES)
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
        eval_start: ``[eval_episodes]`` start states of the next evaluation, drawn with the
            iteration's resets (per-iteration resets), or ``None`` (the evaluation resets).
    """

    agent_state: Any
    env_state: Any
    key: jax.Array
    episode_return: jax.Array
    episode_safety_cost: jax.Array
    iteration: jax.Array
    eval_start: Any = None


def _init(spec: LoopSpec, key, hp=None) -> OnPolicyCarry:
    """Fresh carry of one seed: agent, N reset envs, loop key, zero episode sums."""
    n = spec.config.num_envs
    agent_state, env_state, eval_start, k_loop = loop_parts.init_agent_and_envs(spec, key, hp, n)
    zeros = jnp.zeros((n,), jnp.float32)
    step0 = jnp.zeros((), jnp.int32)
    return OnPolicyCarry(agent_state, env_state, k_loop, zeros, zeros, step0, eval_start)


def _collect_step(spec: LoopSpec, agent_state, fresh, c, key):
    """One step in every env; adds the episodes that end to the ``[3]`` ended sums.

    Args:
        c: ``(env_state [N], episode_return [N], episode_safety_cost [N], ended [3])``
            with ``ended`` = (return sum, safety-cost sum, count) of ended episodes.

    Returns:
        ``(c, (transitions [N], extras, diverged))``, ``diverged`` the step's ``[]`` count of
        diverged envs (``None`` for envs without ``info["diverged"]``).
    """
    env_state, ep_ret, ep_safe, ended = c
    k_act, k_env = jax.random.split(key)
    actions, extras = loop_parts.act_envs(spec, k_act, agent_state, env_state.obs)
    env_state, tr, stepped = loop_parts.step_envs(spec, k_env, env_state, actions, fresh)
    done = jnp.maximum(tr.terminated, tr.truncated)
    ep_ret, ep_safe = ep_ret + tr.reward, ep_safe + tr.safety_cost
    ended = ended + jnp.stack([jnp.sum(done * ep_ret), jnp.sum(done * ep_safe), jnp.sum(done)])
    ep_ret, ep_safe = ep_ret * (1.0 - done), ep_safe * (1.0 - done)
    return (env_state, ep_ret, ep_safe, ended), (tr, extras, loop_parts.diverged_count(stepped))


def _collect(spec: LoopSpec, carry: OnPolicyCarry, key):
    """T steps in N envs -> (carry, Rollout, ended-episode sums ``[3]``, diverged count).

    With per-iteration resets (``OnPolicyConfig.reset_mode``) one batch of reset states is
    drawn before the unroll: N serve every episode end in it, E the next evaluation, and
    N more the training envs' first episodes (``loop_parts.use_starts``).
    """
    key, starts = loop_parts.iteration_resets(spec, key)
    first = carry.iteration == 0
    env_state, fresh, eval_start = loop_parts.use_starts(
        starts, first, carry.env_state, carry.eval_start
    )
    init_c = (env_state, carry.episode_return, carry.episode_safety_cost, jnp.zeros(3, jnp.float32))
    step = functools.partial(_collect_step, spec, carry.agent_state, fresh)
    keys = jax.random.split(key, spec.config.unroll_length)
    (env_state, ep_ret, ep_safe, ended), (trs, extras, div) = jax.lax.scan(step, init_c, keys)
    count = ended[2]
    rollout = Rollout(
        transitions=trs,
        extras=extras,
        last_obs=env_state.obs,
        episode_safety_cost=ended[1] / jnp.maximum(count, 1.0),
        episodes_ended=count,
    )
    carry = carry._replace(
        env_state=env_state,
        episode_return=ep_ret,
        episode_safety_cost=ep_safe,
        eval_start=eval_start,
    )
    return carry, rollout, ended, (None if div is None else div.sum())


def _lr_scale(config: OnPolicyConfig, iteration: jax.Array) -> jax.Array:
    """Baselines' linear decay ``1 - iteration / num_iterations`` (notes §1.6), or 1."""
    if not config.lr_decay:
        return jnp.float32(1.0)
    return 1.0 - iteration.astype(jnp.float32) / config.num_iterations


def _iteration(spec: LoopSpec, carry: OnPolicyCarry, _=None):
    """Collect one rollout and hand it to ``agent.update``.

    Returns:
        ``(carry, (metrics, ended, diverged))``: the iteration's ``[]`` metrics, ``[3]``
        sums and ``[]`` diverged env steps (``None`` if the env does not report them).
    """
    key, k_roll, k_upd = jax.random.split(carry.key, 3)
    lr_scale = _lr_scale(spec.config, carry.iteration)
    carry, rollout, ended, diverged = _collect(spec, carry._replace(key=key), k_roll)
    agent_state, metrics = spec.agent.update(k_upd, carry.agent_state, rollout, lr_scale)
    carry = carry._replace(agent_state=agent_state, iteration=carry.iteration + 1)
    tr = rollout.transitions
    metrics = dict(metrics)
    metrics[M.LEARNING_RATE_SCALE] = lr_scale
    metrics.update(loop_parts.step_metrics(tr.reward.mean(), tr.cost.mean(), tr.safety_cost.mean()))
    return carry, (metrics, ended, diverged)


def _chunk(spec: LoopSpec, carry: OnPolicyCarry, _=None):
    """``iterations_per_eval`` iterations, then one evaluation; the chunk's ``[]`` metrics."""
    cfg = spec.config
    iteration = functools.partial(_iteration, spec)
    scan = jax.lax.scan(iteration, carry, None, length=cfg.iterations_per_eval)
    carry, (metrics, ended, diverged) = scan
    metrics = M.mean(metrics)
    if diverged is not None:
        metrics[M.DIVERGED] = diverged.sum()
    ended = jnp.sum(ended, axis=0)
    metrics["train/episode_return"] = ended[0] / jnp.maximum(ended[2], 1.0)
    metrics["train/episode_safety_cost"] = ended[1] / jnp.maximum(ended[2], 1.0)
    metrics["train/episodes"] = ended[2]
    eval_steps = cfg.eval_max_steps or eval_horizon(spec.env)
    key, evals = loop_parts.evaluate_agent(
        spec, carry.key, carry.agent_state, cfg.eval_episodes, eval_steps, carry.eval_start
    )
    metrics.update(evals)
    metrics[M.ENV_STEPS] = carry.iteration * jnp.int32(cfg.steps_per_iteration)
    return carry._replace(key=key), metrics


def check_agent_env(env: Any, agent: Agent, init) -> None:
    """Raise ``ValueError`` where the agent cannot drive ``env`` (module docstring).

    ``init(key) -> OnPolicyCarry``; only shapes are traced (``jax.eval_shape``).
    """
    name = getattr(env, "name", type(env).__name__)

    def probe(key):
        carry = init(key)
        obs = jax.tree.map(lambda x: x[0], carry.env_state.obs)
        action, extras = agent.act(key, carry.agent_state, obs, False)
        return action, extras, carry.agent_state

    action, extras, state = jax.eval_shape(probe, jax.random.key(0))
    space = getattr(env, "action_space", None)
    n = getattr(space, "n", None)
    integer = jnp.issubdtype(action.dtype, jnp.integer)
    if n is not None and not integer:
        raise ValueError(
            f"{name} has discrete actions (Discrete({n}): an int32 index) but the agent's "
            f"policy gives {action.dtype} actions of shape {action.shape} (a continuous "
            "policy); use the categorical policy: --set action_dist=categorical (pixel "
            "observations: also --set network=nature_cnn --set normalize_obs=false)"
        )
    if n is None and integer:
        raise ValueError(
            f"{name} has continuous actions (action_size {env.action_size}) but the agent's "
            f"policy gives integer actions (a categorical policy); use action_dist=gaussian"
        )
    logits = extras.get("logits") if isinstance(extras, dict) else None
    if n is not None and logits is not None and logits.shape[-1] != n:
        raise ValueError(
            f"{name}: the policy has {logits.shape[-1]} logits but the env has {n} actions "
            f"(indices 0..{n - 1}); build the agent with action_size = {n}"
        )
    duals = getattr(state, "duals", None)
    if getattr(env, "has_safety_cost", True) is False and "lagrange_multiplier" in (duals or {}):
        raise ValueError(
            f"{name} has no safety cost (it is identically 0), so the agent's Lyapunov / "
            "Lagrangian constraint has nothing to act on; train a safe variant of the env "
            "(e.g. pong-safe) or a reward-only algorithm (ppo)"
        )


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
        that does not divide T*N, or an agent that cannot drive the env:
        :func:`check_agent_env`) raise ``ValueError`` here, from an abstract trace
        (``jax.eval_shape``, nothing is compiled).
    """
    if not isinstance(config, OnPolicyConfig):
        raise ValueError(f"config must be an OnPolicyConfig, got {type(config).__name__}")
    spec = LoopSpec(env, env_params, agent, config, hparams)
    init = functools.partial(_init, spec)
    check_agent_env(spec.env, agent, init)
    jax.eval_shape(lambda k: _iteration(spec, init(k)), jax.random.key(0))
    steps_per_eval = config.steps_per_iteration * config.iterations_per_eval
    return loop_parts.make_trainer(
        init, functools.partial(_chunk, spec), config.num_evals, steps_per_eval
    )
