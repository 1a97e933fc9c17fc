"""DDPG: deterministic actor, one Q critic, Gaussian exploration, targets (thesis §4-1).

The thesis names DDPG [26] as the base of LDDPG (Algorithm 1, :mod:`lyajax.agents.lddpg`)
and gives no DDPG hyperparameters; the defaults follow the original code (notes §1.9).

- Actor mu(s): MLP ``actor_hidden`` with ``activation`` and a tanh output, so actions lie
  in [-1, 1] (GLC ``SRDDPG_V8``; HAN's ``SDDPG_V8`` has a linear output and applies tanh only
  at evaluation - not reproduced).
- Exploration (Algorithm 1 "Sample a_t from mu(s) + eps"): ``clip(mu(s) + noise_std N(0, I),
  -1, 1)``. ``noise_std`` = 0.1 (GLC code, in the thesis repo); HAN's DDPG baseline uses
  1.0 in the same normalised units (``noise_std=1.0``). ``act(deterministic=True)`` = mu(s).
- One critic Q(s, a) (MLP on concat(s, a), linear output; notes §1.9 HAN; GLC's twin Qs
  are not used), target (Algorithm 1) ``signal + gamma (1 - terminated) Q'(s', mu'(s'))``
  with the target actor mu' and target critic Q'; loss ``1/2 MSE`` (Algorithm 1 writes the
  mean squared TD error; the 1/2 only scales the step).
- ``objective`` as SAC's: ``"reward"`` maximises r (actor loss ``-mean Q(s, mu(s))``,
  Algorithm 1's ``grad (1/N sum Q(s_i, mu(s_i)))`` ascent) or ``"cost"`` minimises c (actor
  loss ``+mean Q``, HAN ``SDDPG_V8`` for cost tasks).
- One gradient step computes critic and actor losses from the same pre-update parameters
  (as the SAC family, notes §1.0), then Polyak targets of actor and critic with tau.
  Only ``terminated`` stops bootstrapping (the code's truncation-as-terminal is not kept).

Defaults (notes §1.9): actor 256-128 relu, critic 256-256 relu, lr 3e-4 / 3e-4, gamma 0.99,
tau 0.005 (thesis tables' value; the code's), noise 0.1.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax import nets, optim, reduction
from lyajax.agents import common as C
from lyajax.hparams import Traced, hparams_type, owner, traced
from lyajax.losses import sac as S
from lyajax.losses.returns import td_target
from lyajax.types import Agent, OffPolicyBatch
from lyajax.validation import check_choice, check_range, check_widths

FAMILY = "off_policy"
Q_VALUE = "train/q_value"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(Traced):
    """DDPG settings (module docstring; notes §1.9).

    Attributes:
        objective: ``"reward"`` (maximise r) or ``"cost"`` (minimise c).
        activation: hidden activation (code: relu).
        actor_hidden: actor widths (code: 256-128).
        critic_hidden: Q widths (HAN code: 256-256).
        lr_actor: actor lr (code: 3e-4).
        lr_critic: critic lr (code: 3e-4).
        gamma: discount (code: 0.99).
        tau: target smoothing (0.005).
        noise_std: std of the Gaussian exploration noise in [-1, 1] units (GLC: 0.1).
        group_lasso: (lambda1, lambda2) of thesis chapter 7's group lasso on the actor's
            middle layers, applied as a proximal step after each actor step
            (:mod:`lyajax.reduction`); (0, 0) = off.
    """

    objective: str = "cost"
    activation: str = "relu"
    actor_hidden: tuple[int, ...] = (256, 128)
    critic_hidden: tuple[int, ...] = (256, 256)
    lr_actor: float = traced(3e-4)
    lr_critic: float = traced(3e-4)
    gamma: float = traced(0.99)
    tau: float = traced(0.005)
    noise_std: float = traced(0.1)
    group_lasso: tuple[float, ...] = (0.0, 0.0)

    def __post_init__(self):
        validate_ddpg(self, owner(self))
        reduction.check_group_lasso(owner(self), self.group_lasso)


Hparams = hparams_type(Config)


def validate_ddpg(cfg: Any, owner: str) -> None:
    """Checks shared by the DDPG and LDDPG configs."""
    check_choice(owner, "objective", cfg.objective, S.OBJECTIVES)
    check_choice(owner, "activation", cfg.activation, C.ACTIVATIONS)
    C.check_learning(owner, cfg, ("lr_actor", "lr_critic"))
    check_range(owner, "noise_std", cfg.noise_std, 0.0, None)
    check_widths(owner, "actor_hidden", cfg.actor_hidden)
    check_widths(owner, "critic_hidden", cfg.critic_hidden)


def default_config(env_name: str, *, source: str = "code", objective: str | None = None):
    """Defaults for ``env_name``; ``objective`` defaults to reward on ``-safe`` envs, else cost.

    ``source="code"`` (default: the thesis gives no DDPG table) is GLC's noise 0.1;
    ``source="han"`` is HAN's cost-DDPG noise 1.0 (notes §1.9).
    """
    check_choice("ddpg.default_config", "source", source, ("code", "han"))
    obj = objective or C.default_objective(env_name)
    return Config(objective=obj, noise_std=1.0 if source == "han" else 0.1)


class DDPGState(NamedTuple):
    actor: Any
    critic: Any
    target_actor: Any
    target_critic: Any
    opt_actor: Any
    opt_critic: Any
    hparams: Hparams


def actor_init(key, obs_size: int, action_size: int, hidden: Sequence[int]) -> list:
    """Deterministic actor layers ``[obs, *hidden, act]`` (tanh output at apply)."""
    return nets.mlp_init(key, [obs_size, *hidden, action_size])


def actor_apply(params: list, obs: jax.Array, activation: str) -> jax.Array:
    """``[act]`` mu(s) in [-1, 1] for one observation."""
    return nets.mlp_apply(params, obs, activation, final_act="tanh")


def make_act(activation: str):
    """``act(key, state, obs, deterministic=False)``: mu(s), or clipped mu(s) + noise."""

    def act(key, state, obs, deterministic=False):
        mu = actor_apply(state.actor, obs, activation)
        if deterministic:
            return mu, {}
        noise = state.hparams.noise_std * jax.random.normal(key, mu.shape, mu.dtype)
        return jnp.clip(mu + noise, -1.0, 1.0), {}

    return act


def critic_actor_terms(cfg: Any, actor, critic, st: Any, tr) -> tuple:
    """DDPG losses on the main batch (Algorithm 1): ``(q_loss, q_pi_loss, mu'(s'), q_pi)``.

    ``q_pi_loss`` is ``-mean Q(s, mu(s))`` (reward) or ``+mean Q`` (cost), critic frozen;
    ``mu'(s')`` ``[B, act]`` is returned for the Lyapunov target of LDDPG.
    """
    q_batch = C.batched(C.q_apply, cfg.activation)
    mu_batch = jax.vmap(actor_apply, in_axes=(None, 0, None))
    signal = tr.cost if cfg.objective == "cost" else tr.reward
    a_next = mu_batch(st.target_actor, tr.next_obs, cfg.activation)
    next_q = q_batch(st.target_critic, tr.next_obs, a_next)[:, 0]
    target = td_target(signal, tr.terminated, next_q, st.hparams.gamma)
    q_loss = S.critic_loss(q_batch(critic, tr.obs, tr.action), target)
    q_pi = q_batch(jax.lax.stop_gradient(critic), tr.obs, mu_batch(actor, tr.obs, cfg.activation))
    sign = 1.0 if cfg.objective == "cost" else -1.0
    return q_loss, sign * jnp.mean(q_pi[:, 0]), a_next, jnp.mean(q_pi)


#: The differentiated parts, in :func:`losses` and in its gradients.
DDPGParams = C.params_type("DDPGParams", "actor critic")


def params_of(st: DDPGState) -> DDPGParams:
    """The :class:`DDPGParams` of a state (what :func:`losses` differentiates)."""
    return C.params_of(DDPGParams, st)


def losses(cfg: Config, params: DDPGParams, st: DDPGState, batch: OffPolicyBatch):
    """Sum of the DDPG losses (the two touch disjoint parameters) and metrics."""
    q_loss, pi_loss, _, q_pi = critic_actor_terms(cfg, params.actor, params.critic, st, batch.main)
    aux = {M.CRITIC_LOSS: q_loss, M.ACTOR_LOSS: pi_loss, Q_VALUE: q_pi}
    return q_loss + pi_loss, aux


def make(obs_size: int, action_size: int, config: Config) -> Agent:
    """Build the DDPG agent (conventions: :mod:`lyajax.train.off_policy`)."""
    cfg = config
    tx = optim.adam()

    def init(key, hparams: Hparams | None = None) -> DDPGState:
        hp = cfg.hparams(action_size) if hparams is None else hparams
        k_a, k_q = jax.random.split(key)
        actor = actor_init(k_a, obs_size, action_size, cfg.actor_hidden)
        critic = C.q_init(k_q, obs_size, action_size, cfg.critic_hidden, num=1)
        return DDPGState(**C.fresh_networks(tx, actor=actor, critic=critic), hparams=hp)

    def update(key, st: DDPGState, batch: OffPolicyBatch, lr_scale=1.0):
        del key  # deterministic update (no sampling)
        grads, aux = jax.grad(lambda p: losses(cfg, p, st, batch), has_aux=True)(params_of(st))
        hp = st.hparams
        new = C.adam_steps(tx, st, grads, lr_scale, actor=hp.lr_actor, critic=hp.lr_critic)
        new["actor"], aux = reduction.actor_group_lasso(  # chapter 7: exact zeros
            new["actor"], cfg.group_lasso, hp.lr_actor * lr_scale, aux
        )
        targets = C.polyak_targets(st, hp.tau, actor=new["actor"], critic=new["critic"])
        return st._replace(**new, **targets), aux

    return Agent(init=init, act=make_act(cfg.activation), update=update)
