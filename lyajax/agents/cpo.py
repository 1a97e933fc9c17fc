"""CPO: Constrained Policy Optimization (Achiam et al. 2017; thesis §2-1-11, eq. 2-39).

One full-batch trust-region step per rollout (:mod:`lyajax.losses.trust_region`)::

    maximise_theta  E[ratio A]                                    (reward surrogate)
    s.t.            mean KL(pi_old || pi_theta) <= max_kl          (0.01, notes §1.8)
                    J_c(pi_old) + 1/(1-gamma) E[ratio A_c] <= d    (thesis eq. 2-39)

then ``critic_steps`` (10, notes §1.8) full-batch Adam steps on the value V(s) and on the
safety value V_c(s). Advantages A (lambda 0.95) and A_c (lambda 0.5) are GAE
(:mod:`lyajax.losses.gae`, notes §1.8 values); A is normalised (mean 0, std 1, which leaves
the CPO step unchanged up to the baseline shift), A_c is only centred (its scale matters).

Constraint estimator (``Config.constraint_estimator``), with ``b`` the safety cost, the
rollout's ``T*N`` samples standing in for the discounted state distribution as in the
surrogates themselves, and ``c`` the linearised constraint value handed to the CPO step:

- ``"thesis"`` (default): eq. (2-39) with ``J_c(pi_old) = E_{d_pi}[b] / (1-gamma)`` (the
  occupancy identity), so after multiplying by ``(1-gamma)``:
  ``c = mean(b) - (1-gamma) d`` and the constraint function is ``mean(ratio A_c)``.
  ``d`` is thus a DISCOUNTED safety return; ``(1-gamma) d`` is the allowed mean per-step b.
- ``"code"``: the original code's ``T mean(ratio A_c) <= d - S`` (notes §1.8, as in Ray et
  al.'s CPO), ``c = (S - d) / T`` with ``S = Rollout.episode_safety_cost`` (the UNDISCOUNTED
  mean episode safety cost; the code used the GAE safety return at t = 0) and ``T`` the mean
  episode length, estimated as ``T*N / episodes_ended``. If no episode ended, ``S/T`` is
  replaced by ``mean(b)``. The code's ``np.max(d - S, 0)`` quirk (notes §1.8) is not
  reproduced.

Choices between the thesis and the original code (DESIGN.md §2):

- Policy: thesis §5-3-1 (baselines) Gaussian MLP 64-64 tanh with a STATE-INDEPENDENT
  log-std, reused from :mod:`lyajax.agents.onpolicy_common`. The code's 64-32 tanh is
  ``policy_hidden=(64, 32)``; its state-dependent log-sigma head is not provided.
- Critics: thesis §5-3-1 sizes (64-64 tanh) by default; the code's V 256-128 ReLU and
  V_c 256-256 ReLU are ``value_hidden``/``safety_hidden``/``critic_activation``. Plain MSE
  for both (the code's clipped V loss is not reproduced).
- The thesis gives no CPO constants; these follow the code (notes §1.8): gamma 0.995,
  lambda 0.95 / 0.5, max_kl 0.01, 10 CG iterations, damping 1e-5 (``cg_damping``; 0.1 as in
  Ray et al. is a common, more conservative choice), backtracking 0.8 x 15, critic lr 1e-4
  decayed linearly (the trainer's ``lr_scale``, ``OnPolicyConfig.lr_decay``), threshold
  d = 0 (CPO config), Fisher products on the full batch (``fvp_subsample = 1``; the code's
  0.2 is available).
- Batch: the code's 10 000 env steps per iteration is an on-policy trainer setting
  (``num_envs x unroll_length``), see :data:`lyajax.algos.LOOP_DEFAULTS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from lyajax import metrics as M
from lyajax import optim
from lyajax.agents import onpolicy_common as opc
from lyajax.agents.common import ACTIVATIONS
from lyajax.distributions import gaussian_entropy, gaussian_kl, gaussian_log_prob
from lyajax.hparams import Traced, hparams_type, owner, traced
from lyajax.losses import trust_region as tr
from lyajax.losses.gae import gae_batch
from lyajax.types import Agent, Rollout
from lyajax.validation import check_choice, check_positive_int, check_range, check_widths

FAMILY = "on_policy"
ESTIMATORS = ("thesis", "code")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(Traced):
    """CPO settings (sources in the module docstring)."""

    policy_hidden: tuple[int, ...] = (64, 64)  # thesis §5-3-1; code (64, 32)
    value_hidden: tuple[int, ...] = (64, 64)  # thesis §5-3-1; code (256, 128)
    safety_hidden: tuple[int, ...] = (64, 64)  # thesis §5-3-1; code (256, 256)
    critic_activation: str = "tanh"  # thesis §5-3-1; code relu
    init_log_std: float = 0.0  # baselines log-std init
    normalize_obs: bool = False  # running obs normalisation (the CPO code has none)
    gamma: float = traced(0.995)  # discount (code, notes §1.8)
    gae_lambda: float = traced(0.95)  # reward GAE lambda (code)
    safety_gae_lambda: float = traced(0.5)  # safety GAE lambda (code)
    max_kl: float = traced(0.01)  # trust-region radius delta (code; Achiam et al.)
    cg_iters: int = 10  # conjugate-gradient iterations (code)
    cg_damping: float = traced(1e-5)  # Fisher damping (code; 0.1 in Ray et al. 2019)
    backtrack_factor: float = 0.8  # line-search shrink factor (code)
    backtrack_steps: int = 15  # line-search candidates (code)
    fvp_subsample: float = 1.0  # fraction of the batch used for Fisher products (code 0.2)
    safety_threshold: float = traced(0.0)  # d of eq. (2-39) (code CPO config: 0)
    constraint_estimator: str = "thesis"  # "thesis" or "code" (module docstring)
    value_lr: float = traced(1e-4)  # Adam lr of V (code)
    safety_lr: float = traced(1e-4)  # Adam lr of V_c / L (code)
    critic_steps: int = 10  # full-batch Adam steps per critic and iteration (code)

    def __post_init__(self):
        o = owner(self)
        for name in ("policy_hidden", "value_hidden", "safety_hidden"):
            check_widths(o, name, getattr(self, name))
        check_choice(o, "critic_activation", self.critic_activation, ACTIVATIONS)
        check_choice(o, "constraint_estimator", self.constraint_estimator, ESTIMATORS)
        check_range(o, "init_log_std", self.init_log_std, -5.0, 2.0)
        check_range(o, "gamma", self.gamma, 0.0, 1.0, hi_open=True)
        check_range(o, "gae_lambda", self.gae_lambda, 0.0, 1.0)
        check_range(o, "safety_gae_lambda", self.safety_gae_lambda, 0.0, 1.0)
        check_range(o, "max_kl", self.max_kl, 0.0, 1.0, lo_open=True)
        check_positive_int(o, "cg_iters", self.cg_iters)
        check_range(o, "cg_damping", self.cg_damping, 0.0, 10.0)
        check_range(
            o, "backtrack_factor", self.backtrack_factor, 0.0, 1.0, lo_open=True, hi_open=True
        )
        check_positive_int(o, "backtrack_steps", self.backtrack_steps)
        check_range(o, "fvp_subsample", self.fvp_subsample, 0.0, 1.0, lo_open=True)
        check_range(o, "safety_threshold", self.safety_threshold, 0.0, None)
        check_range(o, "value_lr", self.value_lr, 0.0, 1.0, lo_open=True)
        check_range(o, "safety_lr", self.safety_lr, 0.0, 1.0, lo_open=True)
        check_positive_int(o, "critic_steps", self.critic_steps)


Hparams = hparams_type(Config)


def default_config(env_name: str = "") -> Config:
    """CPO defaults; the thesis gives no per-env CPO table, so they are env-independent."""
    del env_name
    return Config()


# --- shared pieces (also used by LCPO) ------------------------------------------------


def init_params(key, obs_size: int, action_size: int, config: Config) -> dict:
    """``{"policy", "value", "safety"}`` parameter pytrees."""
    kp, kv, ks = jax.random.split(key, 3)
    return {
        "policy": opc.policy_init(
            kp, obs_size, action_size, config.policy_hidden, config.init_log_std
        ),
        "value": opc.value_init(kv, obs_size, config.value_hidden),
        "safety": opc.value_init(ks, obs_size, config.safety_hidden),
    }


def make_act(config: Config):
    """``act(key, state, obs, deterministic=False) -> (action, extras)`` for ONE obs
    (the tanh policy of :func:`lyajax.agents.onpolicy_common.make_act`)."""
    return opc.make_act(config.normalize_obs)


def values(params, obs: jax.Array, activation: str) -> jax.Array:
    """``V(s)`` for any leading shape ``[..., obs] -> [...]``."""
    return opc.value_apply(params, obs, activation)


def fit_critic(params, opt_state, tx, obs, targets, lr, steps: int, activation: str):
    """``steps`` full-batch Adam steps on ``0.5 mean((V(s) - target)^2)`` (notes §1.8).

    Returns ``(params, opt_state, loss_before)``.
    """
    targets = jax.lax.stop_gradient(targets)

    def loss_fn(p):
        return 0.5 * jnp.mean(jnp.square(values(p, obs, activation) - targets))

    def step(carry, _):
        p, o = carry
        loss, grads = jax.value_and_grad(loss_fn)(p)
        p, o = optim.apply(tx, o, p, grads, lr)
        return (p, o), loss

    (params, opt_state), losses = jax.lax.scan(step, (params, opt_state), None, length=steps)
    return params, opt_state, losses[0]


def policy_step(key, policy, batch, constraint_weights, c, hp, config: Config):
    """One CPO step of the policy on the whole batch (thesis eq. 2-39).

    Args:
        key: PRNG key (Fisher-product subsample).
        policy: policy params at collection time (theta_old).
        batch: dict with ``obs [B, obs]`` (normalised as at collection), ``action [B, act]``,
            ``adv [B]`` (reward advantages, normalised).
        constraint_weights: ``[B]`` ``w`` of the constraint function ``mean(ratio * w)``.
        c: ``[]`` constraint value at theta_old (``<= 0`` feasible), same units.
        hp: :class:`Hparams` (``max_kl``, ``cg_damping``).

    Returns:
        ``(new_policy, metrics)``.
    """
    flat, unravel = ravel_pytree(policy)
    obs, action = batch["obs"], batch["action"]
    mean_old, log_std_old = jax.lax.stop_gradient(opc.policy_apply(policy, obs))
    logp_old = gaussian_log_prob(action, mean_old, log_std_old)
    adv, w = jax.lax.stop_gradient(batch["adv"]), jax.lax.stop_gradient(constraint_weights)

    def evaluate(theta, sub=None):
        o, m0, s0 = (obs, mean_old, log_std_old) if sub is None else sub
        mean, log_std = opc.policy_apply(unravel(theta), o)
        kl = jnp.mean(gaussian_kl(m0, s0, mean, log_std))
        if sub is not None:
            return kl, None, None
        ratio = jnp.exp(gaussian_log_prob(action, mean, log_std) - logp_old)
        return kl, jnp.mean(ratio * adv), jnp.mean(ratio * w)

    n = obs.shape[0]
    m = max(1, int(round(config.fvp_subsample * n)))
    idx = jax.random.permutation(key, n)[:m] if m < n else jnp.arange(n)
    sub = (obs[idx], mean_old[idx], log_std_old[idx])
    fvp = tr.fisher_vector_product(lambda th: evaluate(th, sub)[0], flat, hp.cg_damping)
    g = jax.grad(lambda th: evaluate(th)[1])(flat)
    b = jax.grad(lambda th: evaluate(th)[2])(flat)
    sol = tr.cpo_direction(g, b, c, fvp, hp.max_kl, config.cg_iters)
    res = tr.backtracking_line_search(
        evaluate,
        flat,
        sol.step,
        hp.max_kl,
        c,
        sol.case,
        config.backtrack_factor,
        config.backtrack_steps,
    )
    _, surr0, cons0 = evaluate(flat)
    metrics = _step_metrics(sol, res, surr0, cons0, c)
    metrics[M.ENTROPY] = jnp.mean(gaussian_entropy(log_std_old))
    return unravel(res.theta), metrics


def _step_metrics(sol: tr.CPOStep, res: tr.LineSearchResult, surr0, cons0, c) -> dict:
    """Diagnostics of one CPO step (``train/lagrange_multiplier`` is the dual nu)."""
    return {
        M.LAGRANGE_MULTIPLIER: sol.nu,
        "train/kl_multiplier": sol.lam,
        "train/cpo_case": sol.case.astype(jnp.float32),
        "train/kl": res.kl,
        "train/step_fraction": res.step_fraction,
        "train/line_search_accepted": res.accepted.astype(jnp.float32),
        "train/surrogate_improvement": res.surrogate - surr0,
        "train/constraint_value": c,
        "train/constraint_change": res.constraint - cons0,
        "train/predicted_constraint": sol.predicted_constraint,
    }


class Prepared(NamedTuple):
    """Rollout quantities every trust-region agent needs (leading axes ``[T, N]``)."""

    obs: jax.Array  # normalised s
    next_obs: jax.Array  # normalised true s'
    adv: jax.Array  # reward GAE advantages
    value_targets: jax.Array  # reward lambda-returns


def prepare(state, rollout: Rollout, config: Config) -> Prepared:
    """Normalise observations, evaluate V and compute the reward GAE (notes §1.8)."""
    trs, hp = rollout.transitions, state.hparams
    obs = opc.normalize_obs(state.obs_stats, trs.obs, config.normalize_obs)
    nxt = opc.normalize_obs(state.obs_stats, trs.next_obs, config.normalize_obs)
    act = config.critic_activation
    v, v_next = values(state.params["value"], obs, act), values(state.params["value"], nxt, act)
    adv, ret = gae_batch(
        trs.reward, v, v_next, trs.terminated, trs.truncated, hp.gamma, hp.gae_lambda
    )
    return Prepared(obs, nxt, adv, ret)


def trust_region_update(
    key, state, rollout: Rollout, lr_scale, config: Config, constraint: Callable, tx
) -> tuple[Any, dict]:
    """Shared CPO/LCPO update: policy step, 10+10 critic steps, obs-stat update.

    ``constraint(state, rollout, prepared) -> (weights [T, N], c [], safety_targets [T, N],
    extra_metrics)`` defines the algorithm: the constraint function ``mean(ratio * w)``,
    its value ``c`` at theta_old, and the regression targets of the ``safety`` network.
    """
    hp, params = state.hparams, state.params
    prep = prepare(state, rollout, config)
    w, c, safety_targets, extra = constraint(state, rollout, prep)
    flat = opc.flatten_time_env
    adv = flat(prep.adv)
    batch = {
        "obs": flat(prep.obs),
        "action": flat(rollout.transitions.action),
        "adv": (adv - jnp.mean(adv)) / (jnp.std(adv) + 1e-8),
    }
    policy, metrics = policy_step(key, params["policy"], batch, flat(w), c, hp, config)
    act, steps = config.critic_activation, config.critic_steps
    value, opt_v, v_loss = fit_critic(
        params["value"],
        state.opt_state["value"],
        tx,
        batch["obs"],
        flat(prep.value_targets),
        hp.value_lr * lr_scale,
        steps,
        act,
    )
    safety, opt_s, s_loss = fit_critic(
        params["safety"],
        state.opt_state["safety"],
        tx,
        batch["obs"],
        flat(safety_targets),
        hp.safety_lr * lr_scale,
        steps,
        act,
    )
    obs_stats = state.obs_stats
    if config.normalize_obs:
        obs_stats = opc.stats_update(obs_stats, flat(rollout.transitions.obs))
    new_state = state._replace(
        params={"policy": policy, "value": value, "safety": safety},
        opt_state={"value": opt_v, "safety": opt_s},
        obs_stats=obs_stats,
        num_updates=state.num_updates + 1,
    )
    metrics.update(extra)
    metrics["train/value_loss"] = v_loss
    metrics["train/safety_value_loss"] = s_loss
    return new_state, metrics


def init_state(key, obs_size, action_size, config: Config, hparams, duals: dict, tx):
    """An :class:`~lyajax.agents.onpolicy_common.OnPolicyState` for a trust-region agent."""
    params = init_params(key, obs_size, action_size, config)
    return opc.OnPolicyState(
        params=params,
        opt_state={"value": tx.init(params["value"]), "safety": tx.init(params["safety"])},
        obs_stats=opc.stats_init(obs_size),
        hparams=hparams,
        duals=duals,
        num_updates=jnp.zeros((), jnp.int32),
    )


# --- CPO ------------------------------------------------------------------------------


def cpo_constraint(config: Config):
    """Constraint of eq. (2-39) on the GAE safety advantage (module docstring)."""

    def constraint(state, rollout: Rollout, prep: Prepared):
        trs, hp, act = rollout.transitions, state.hparams, config.critic_activation
        vc = values(state.params["safety"], prep.obs, act)
        vc_next = values(state.params["safety"], prep.next_obs, act)
        adv_c, ret_c = gae_batch(
            trs.safety_cost,
            vc,
            vc_next,
            trs.terminated,
            trs.truncated,
            hp.gamma,
            hp.safety_gae_lambda,
        )
        mean_b = jnp.mean(trs.safety_cost)
        if config.constraint_estimator == "thesis":
            c = mean_b - (1.0 - hp.gamma) * hp.safety_threshold
        else:
            ended = rollout.episodes_ended
            ep_len = trs.safety_cost.size / jnp.maximum(ended, 1.0)
            per_step = jnp.where(ended > 0, rollout.episode_safety_cost / ep_len, mean_b)
            c = per_step - hp.safety_threshold / ep_len
        extra = {"train/safety_advantage": jnp.mean(adv_c), "train/mean_safety_cost": mean_b}
        return adv_c - jnp.mean(adv_c), c, ret_c, extra

    return constraint


def trust_region_agent(
    obs_size: int, action_size: int, config: Config, constraint: Callable, fresh_duals, next_duals
) -> Agent:
    """The :class:`~lyajax.types.Agent` of a trust-region agent (CPO, LCPO), one Adam ``tx``.

    ``init(key, hparams=None)``: :func:`init_state` with ``hparams`` or ``config.hparams()``
    and the duals ``fresh_duals()``. ``update(key, state, rollout, lr_scale=1.0)``:
    :func:`trust_region_update` with ``constraint``, then the duals and metrics
    ``next_duals(state, rollout, metrics) -> (duals, metrics)`` (``state`` the one before).
    """
    tx = optim.adam()

    def init(key, hparams=None):
        hp = config.hparams() if hparams is None else hparams
        return init_state(key, obs_size, action_size, config, hp, fresh_duals(), tx)

    def update(key, state, rollout: Rollout, lr_scale=1.0):
        new, metrics = trust_region_update(key, state, rollout, lr_scale, config, constraint, tx)
        duals, metrics = next_duals(state, rollout, metrics)
        return new._replace(duals=duals), metrics

    return Agent(init=init, act=make_act(config), update=update)


def make(obs_size: int, action_size: int, config: Config | None = None) -> Agent:
    """Build the CPO agent (``init(key, hparams=None)``, ``act``, ``update``)."""
    config = config or Config()

    def fresh_duals():
        return {"lagrange_multiplier": jnp.zeros((), jnp.float32)}

    def next_duals(state, rollout, metrics):
        return {"lagrange_multiplier": metrics[M.LAGRANGE_MULTIPLIER]}, metrics

    constraint = cpo_constraint(config)
    return trust_region_agent(obs_size, action_size, config, constraint, fresh_duals, next_duals)
