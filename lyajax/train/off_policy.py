"""The off-policy trainer: one ``lax.scan`` of collect-k-steps / take-m-gradient-steps.

Conventions every off-policy agent follows (SAC, LAC here; LSAC, SSAC, DDPG, LDDPG):

- **Hparams.** Each agent module defines ``Hparams``, a NamedTuple of float32 ``[]``
  scalars (learning rates, gamma, alpha3, target entropy, tau, initial values, clip
  limits), and ``Config.hparams() -> Hparams``. ``agent.init(key, hparams=None)`` stores
  them in the agent state (``state.hparams``; ``None`` means ``config.hparams()``) and
  ``update`` reads them from there, so a vmapped ``Hparams`` batch is a sweep.
- **act.** ``agent.act(key, state, obs, deterministic=False) -> (action, extras)`` for one
  ``[obs]``; ``action`` ``[act]`` in [-1, 1] (the env rescales it), ``extras`` a dict
  (may be empty). The trainer vmaps it over envs.
- **update.** ``agent.update(key, state, batch, lr_scale) -> (state, metrics)`` with
  ``batch`` an :class:`lyajax.types.OffPolicyBatch` and ``lr_scale`` a ``[]`` float32
  factor in [0, 1] that the agent multiplies into the learning rates it decays (linear
  decay to 0 over the budget, notes §1.0; 1.0 when ``OffPolicyConfig.lr_decay`` is off).
  ``metrics`` is a flat dict of ``[]`` scalars named as in :mod:`lyajax.train.metrics`.
  The trainer runs m updates per iteration with ``lax.scan`` and reports their mean.
- **Batch.** ``batch.main`` is ``[batch_size]`` from the main buffer (with replacement);
  ``batch.edge`` is ``[edge_batch_size]`` from the edge buffer D_c when
  ``edge_buffer_size > 0`` (else the main batch again, with ``edge_ready`` false);
  ``batch.edge_ready`` is true once D_c holds more than ``edge_min_size`` transitions;
  ``batch.horizon_cost`` is ``[batch_size]`` N-step cost sums when ``horizon > 0`` (LAC's
  ``horizon`` Lyapunov, notes §1.2), else ``None``.
- **Edge set.** A transition enters D_c iff its ``safety_cost > 0`` (the code's
  ``judge_safety_func``, notes §1.4).
- **Trainer.** ``make_train(env, env_params, agent, config, hparams=None)`` returns a
  :class:`lyajax.types.Trainer`: ``init(key, hparams=None) -> carry``,
  ``run(carry, num_chunks) -> (carry, metrics)``, ``train(key, hparams=None)``. So
  ``jax.vmap(trainer.train)(keys)`` sweeps seeds and ``jax.vmap(trainer.train)(keys, hb)``
  sweeps hyperparameters. Each chunk ends with one deterministic evaluation on separate
  eval envs (:func:`lyajax.rollout.evaluate`); metrics leaves are ``[num_chunks]``. For
  envs that report ``info["diverged"]`` (the MJX tasks) ``train/diverged`` counts the
  chunk's diverged env steps (summed over envs) and ``eval/diverged`` the evaluation
  episodes that ended in one.
- **Warm-up.** The first ``warmup_steps`` env steps use uniform random actions and no
  gradient step is applied before then (code: training starts after ``min_memory_size =
  1000`` transitions, notes §1.0). Updates are computed but discarded (``jnp.where``)
  during warm-up so the scan has a static body.
- **Time limits.** Transitions keep ``terminated`` and ``truncated`` apart; agents stop
  bootstrapping on ``terminated`` only (the code's time-limit-as-terminal bug, notes §1.0,
  is not reproduced; DESIGN.md §2).

The loop is pure and contains no host syncs; jit it at the call site.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax import buffers, rollout
from lyajax import metrics as M
from lyajax.train import loop_parts
from lyajax.train.loop_parts import LoopSpec
from lyajax.types import Agent, OffPolicyBatch, Trainer, Transition
from lyajax.validation import check_choice, check_positive_int, check_range

_OWNER = "OffPolicyConfig"


@dataclasses.dataclass(frozen=True, kw_only=True)
class OffPolicyConfig:
    """Shape-determining (static) settings of the off-policy loop (notes §1.0 defaults).

    Attributes:
        num_envs: parallel training envs.
        total_steps: env-step budget summed over envs (rounded down to whole chunks).
        steps_per_iter: env steps per iteration summed over envs, k (code: 100).
        grad_steps_per_iter: gradient steps per iteration, m (code: 50 GLC / 80 HAN LAC).
        batch_size: main minibatch size (Tables 5-2/5-3: 256).
        buffer_size: main buffer capacity in transitions (code: 1e6), capped at total_steps.
        warmup_steps: random-action env steps before the first update (code: 1000).
        eval_every: env steps between evaluations (code: 2048), rounded to whole iterations.
        eval_episodes: deterministic evaluation episodes per evaluation (code: 10).
        edge_buffer_size: capacity of the edge buffer D_c, capped at total_steps; 0
            disables it (LSAC code: 1e6).
        edge_batch_size: minibatch size drawn from D_c (code: 256).
        edge_min_size: D_c must hold MORE than this many transitions for ``edge_ready``
            (code: 256, notes §1.4).
        horizon: N of the N-step cost sums handed to the agent; 0 = none (LAC ``horizon``
            Lyapunov needs it equal to its own N).
        lr_decay: linear learning-rate decay to 0 over the budget (notes §1.0).
        deterministic_collection: after the warm-up, collect with the policy's mean action
            instead of a sample (the thesis-era LAC code collected with
            ``choose_action(s, True)`` for LAC and for its SAC baseline, notes §3; off by
            default: the algorithms as published explore with the stochastic policy).
        reset_mode: auto-reset as in ``OnPolicyConfig.reset_mode``: ``"per_step"`` (a new
            ``env.reset`` at every step), ``"per_iteration"`` (one reset state per env per
            iteration of k steps) or ``"auto"`` (per_iteration for envs with
            ``costly_reset``, i.e. MJX and brax; ``lyajax.rollout.reset_per_step``).
    """

    num_envs: int = 1
    total_steps: int = 100_000
    steps_per_iter: int = 100
    grad_steps_per_iter: int = 50
    batch_size: int = 256
    buffer_size: int = 1_000_000
    warmup_steps: int = 1000
    eval_every: int = 2048
    eval_episodes: int = 10
    edge_buffer_size: int = 0
    edge_batch_size: int = 256
    edge_min_size: int = 256
    horizon: int = 0
    lr_decay: bool = True
    deterministic_collection: bool = False
    reset_mode: str = "auto"

    def __post_init__(self):
        for f in ("num_envs", "total_steps", "steps_per_iter", "grad_steps_per_iter"):
            check_positive_int(_OWNER, f, getattr(self, f))
        for f in ("batch_size", "eval_every", "eval_episodes", "edge_batch_size"):
            check_positive_int(_OWNER, f, getattr(self, f))
        for f in ("warmup_steps", "edge_buffer_size", "edge_min_size", "horizon"):
            check_positive_int(_OWNER, f, getattr(self, f), minimum=0)
        check_positive_int(_OWNER, "buffer_size", self.buffer_size, minimum=self.num_envs)
        check_choice(_OWNER, "reset_mode", self.reset_mode, rollout.RESET_MODES)
        if self.steps_per_iter % self.num_envs:
            raise ValueError(
                f"{_OWNER}.steps_per_iter = {self.steps_per_iter} must be a multiple of "
                f"num_envs = {self.num_envs}"
            )
        if self.total_steps < self.steps_per_eval:
            raise ValueError(
                f"{_OWNER}.total_steps = {self.total_steps} is below one evaluation chunk "
                f"({self.steps_per_eval} env steps); allowed: >= {self.steps_per_eval}"
            )
        check_range(_OWNER, "batch_size", self.batch_size, 1, self.capacity)
        if self.edge_buffer_size:
            check_range(_OWNER, "edge_buffer_size", self.edge_buffer_size, self.num_envs)
            check_range(_OWNER, "edge_batch_size", self.edge_batch_size, 1, self.edge_buffer_size)
            check_range(_OWNER, "edge_min_size", self.edge_min_size, 0, self.edge_buffer_size - 1)
        if self.horizon > self.rows:
            raise ValueError(
                f"{_OWNER}.horizon = {self.horizon} exceeds the buffer's {self.rows} time rows"
            )

    @property
    def env_steps_per_iter(self) -> int:
        """Steps each env takes per iteration."""
        return self.steps_per_iter // self.num_envs

    @property
    def iters_per_eval(self) -> int:
        return max(1, round(self.eval_every / self.steps_per_iter))

    @property
    def steps_per_eval(self) -> int:
        return self.iters_per_eval * self.steps_per_iter

    @property
    def num_evals(self) -> int:
        return self.total_steps // self.steps_per_eval

    @property
    def budget(self) -> int:
        """Env steps actually taken (``total_steps`` rounded down to whole chunks)."""
        return self.num_evals * self.steps_per_eval

    @property
    def most_stored(self) -> int:
        """The most transitions a run can store: its budget (at least one per env)."""
        return max(self.total_steps, self.num_envs)

    @property
    def rows(self) -> int:
        """Time rows of the main buffer (capacity per env)."""
        return max(1, min(self.buffer_size, self.most_stored) // self.num_envs)

    @property
    def capacity(self) -> int:
        return self.rows * self.num_envs

    @property
    def edge_capacity(self) -> int:
        """Slots of the edge buffer: ``edge_buffer_size`` capped at the budget, like the main
        buffer (a run never stores more transitions than it takes, and sampling draws from
        the filled slots only, so the cap changes memory, not results)."""
        return min(self.edge_buffer_size, self.most_stored)


class OffPolicyCarry(NamedTuple):
    """Everything the loop carries (one seed).

    ``eval_start``: ``[eval_episodes]`` start states of the next evaluation, drawn with the
    iteration's resets (per-iteration resets, ``loop_parts.use_starts``), or ``None``.
    """

    agent: Any
    env: Any
    buffer: buffers.ReplayState
    edge: buffers.EdgeState | None
    key: jax.Array
    env_steps: jax.Array
    eval_start: Any = None


def _zero_transition(env, env_params) -> Transition:
    """A zero ``Transition`` for one env step with the env's dtypes (buffer template)."""

    def example():
        st = env.reset(jax.random.key(0), env_params)
        f = jnp.zeros((), jnp.float32)
        return Transition(
            obs=jnp.zeros((env.obs_size,), st.obs.dtype),
            action=jnp.zeros((env.action_size,), jnp.float32),
            reward=f,
            cost=f,
            safety_cost=f,
            next_obs=jnp.zeros((env.obs_size,), st.obs.dtype),
            terminated=f,
            truncated=f,
        )

    shapes = jax.eval_shape(example)  # abstract: nothing runs when make_train is called
    return jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)


def _init(spec: LoopSpec, example: Transition, key, hp=None) -> OffPolicyCarry:
    """Fresh carry of one seed: agent, N reset envs, empty buffers, loop key, 0 steps."""
    cfg = spec.config
    init = loop_parts.init_agent_and_envs(spec, key, hp, cfg.num_envs)
    agent_state, env_state, eval_start, k_loop = init
    edge = buffers.edge_init(example, cfg.edge_capacity) if cfg.edge_buffer_size else None
    return OffPolicyCarry(
        agent=agent_state,
        env=env_state,
        buffer=buffers.replay_init(example, cfg.rows, cfg.num_envs),
        edge=edge,
        key=k_loop,
        env_steps=jnp.zeros((), jnp.int32),
        eval_start=eval_start,
    )


def _collect_step(spec: LoopSpec, fresh, carry: OffPolicyCarry, key):
    """One step in every env (uniform random actions during warm-up); store it in D and D_c.

    ``fresh``: ``[N]`` reset states for the episodes that end, or ``None`` (reset per step).

    Returns:
        ``(carry, (reward, cost, safety_cost, diverged))``: the step's ``[]`` means over envs
        and its count of diverged envs (``None`` for envs without ``info["diverged"]``).
    """
    cfg = spec.config
    k_act, k_rand, k_env = jax.random.split(key, 3)
    det = cfg.deterministic_collection
    acts, _ = loop_parts.act_envs(spec, k_act, carry.agent, carry.env.obs, deterministic=det)
    rand = jax.random.uniform(k_rand, acts.shape, jnp.float32, -1.0, 1.0)
    acts = jnp.where(carry.env_steps < cfg.warmup_steps, rand, acts)
    env_state, tr, stepped = loop_parts.step_envs(spec, k_env, carry.env, acts, fresh)
    buf = buffers.replay_add(carry.buffer, tr)
    edge = carry.edge
    if edge is not None:
        edge = buffers.edge_add(edge, tr, tr.safety_cost > 0)
    env_steps = carry.env_steps + cfg.num_envs
    carry = carry._replace(env=env_state, buffer=buf, edge=edge, env_steps=env_steps)
    diverged = loop_parts.diverged_count(stepped)
    return carry, (tr.reward.mean(), tr.cost.mean(), tr.safety_cost.mean(), diverged)


def _sample_batch(config: OffPolicyConfig, key, carry: OffPolicyCarry) -> OffPolicyBatch:
    """One minibatch from D (and D_c when enabled), with the N-step cost sums if asked."""
    k_main, k_edge = jax.random.split(key)
    main, hcost = buffers.replay_sample(k_main, carry.buffer, config.batch_size, config.horizon)
    if carry.edge is None:
        return OffPolicyBatch(main, main, jnp.zeros((), bool), hcost)
    edge = buffers.edge_sample(k_edge, carry.edge, config.edge_batch_size)
    return OffPolicyBatch(main, edge, carry.edge.size > config.edge_min_size, hcost)


def _lr_scale(config: OffPolicyConfig, steps_before: jax.Array) -> jax.Array:
    """lr0 (1 - steps/budget) with the steps taken before this iteration (notes §1.0)."""
    if not config.lr_decay:
        return jnp.float32(1.0)
    return jnp.clip(1.0 - steps_before / config.budget, 0.0, 1.0)


def _learn(spec: LoopSpec, key, carry: OffPolicyCarry, lr_scale, ready):
    """m gradient steps on fresh minibatches, kept only once ``ready`` (static scan body).

    Returns:
        ``(agent_state, metrics)``: the updated state where ``ready`` else the old one,
        and the agent's metrics ``[m]`` per gradient step.
    """

    def grad_step(agent_state, k):
        k_batch, k_agent = jax.random.split(k)
        batch = _sample_batch(spec.config, k_batch, carry)
        return spec.agent.update(k_agent, agent_state, batch, lr_scale)

    keys = jax.random.split(key, spec.config.grad_steps_per_iter)
    new_agent, upd = jax.lax.scan(grad_step, carry.agent, keys)
    agent_state = jax.tree.map(lambda a, b: jnp.where(ready, a, b), new_agent, carry.agent)
    return agent_state, upd


def _iteration(spec: LoopSpec, carry: OffPolicyCarry, _=None):
    """Collect k env steps, then take m gradient steps (after warm-up).

    Returns:
        ``(carry, (stats, ready, diverged))``: ``stats`` the iteration's ``[]`` metrics,
        ``ready`` whether its update was applied, ``diverged`` its ``[]`` count of diverged
        env steps (``None`` if the env does not report divergence).
    """
    cfg = spec.config
    key, k_col, k_upd = jax.random.split(carry.key, 3)
    steps_before = carry.env_steps.astype(jnp.float32)
    carry = carry._replace(key=key)
    k_col, starts = loop_parts.iteration_resets(spec, k_col)
    env_state, fresh, eval_start = loop_parts.use_starts(
        starts, carry.env_steps == 0, carry.env, carry.eval_start
    )
    carry = carry._replace(env=env_state, eval_start=eval_start)
    collect = functools.partial(_collect_step, spec, fresh)
    carry, (*step_stats, diverged) = jax.lax.scan(
        collect, carry, jax.random.split(k_col, cfg.env_steps_per_iter)
    )
    ready = (carry.env_steps >= cfg.warmup_steps) & (carry.buffer.rows >= max(cfg.horizon, 1))
    lr_scale = _lr_scale(cfg, steps_before)
    agent_state, upd = _learn(spec, k_upd, carry, lr_scale, ready)
    stats = M.mean(upd)
    stats[M.LEARNING_RATE_SCALE] = lr_scale
    stats.update(loop_parts.step_metrics(*(s.mean() for s in step_stats)))
    diverged = None if diverged is None else diverged.sum()
    return carry._replace(agent=agent_state), (stats, ready, diverged)


def _chunk(spec: LoopSpec, carry: OffPolicyCarry, _=None):
    """``iters_per_eval`` iterations, then one evaluation; the chunk's ``[]`` metrics.

    ``train/...`` agent metrics average over the iterations that updated; the per-step
    signal means over all of them; ``train/diverged`` sums the chunk's diverged env steps.
    """
    cfg = spec.config
    iteration = functools.partial(_iteration, spec)
    scan = jax.lax.scan(iteration, carry, None, length=cfg.iters_per_eval)
    carry, (stats, ready, diverged) = scan
    out = M.masked_mean({k: v for k, v in stats.items() if k.startswith("train/")}, ready)
    for k in loop_parts.STEP_NAMES:
        out[k] = stats[k].mean()
    if diverged is not None:
        out[M.DIVERGED] = diverged.sum()
    key, evals = loop_parts.evaluate_agent(
        spec,
        carry.key,
        carry.agent,
        cfg.eval_episodes,
        rollout.eval_horizon(spec.env),
        carry.eval_start,
    )
    carry = carry._replace(key=key)
    out.update(evals)
    out[M.ENV_STEPS] = carry.env_steps
    out[M.BUFFER_SIZE] = buffers.replay_size(carry.buffer).astype(jnp.float32)
    edge_size = carry.edge.size if carry.edge is not None else jnp.zeros((), jnp.int32)
    out[M.EDGE_BUFFER_SIZE] = edge_size.astype(jnp.float32)
    return carry, out


def make_train(
    env: Any, env_params: Any, agent: Agent, config: OffPolicyConfig, hparams: Any = None
) -> Trainer:
    """Build the pure off-policy training functions (see the module docstring).

    Args:
        env: an env with the protocol of DESIGN.md §4 (``obs_size``, ``action_size``,
            ``max_steps``, ``reset``, ``step``), e.g. from ``envs_jax.make``.
        env_params: its params (used for training and evaluation envs).
        agent: an off-policy :class:`lyajax.types.Agent`.
        config: static loop settings.
        hparams: default agent ``Hparams`` when ``init``/``train`` get none (``None``:
            the agent's own defaults).

    Returns:
        A :class:`lyajax.types.Trainer`.
    """
    if not isinstance(config, OffPolicyConfig):
        raise ValueError(f"make_train: config must be an OffPolicyConfig, got {type(config)}")
    spec = LoopSpec(env, env_params, agent, config, hparams)
    init = functools.partial(_init, spec, _zero_transition(env, env_params))
    chunk = functools.partial(_chunk, spec)
    return loop_parts.make_trainer(init, chunk, config.num_evals, config.steps_per_eval)


def check_budget(config: OffPolicyConfig) -> dict[str, int]:
    """Derived sizes of a config, for logs (all static ints)."""
    return {
        "num_evals": config.num_evals,
        "iters_per_eval": config.iters_per_eval,
        "steps_per_eval": config.steps_per_eval,
        "budget": config.budget,
        "buffer_capacity": config.capacity,
        "grad_steps": config.num_evals * config.iters_per_eval * config.grad_steps_per_iter,
        "grad_steps_per_env_step_x1000": math.floor(
            1000 * config.grad_steps_per_iter / config.steps_per_iter
        ),
    }
