"""LDDPG, Lyapunov-based DDPG (thesis §4-1, Algorithm 1).

DDPG (:mod:`lyajax.agents.ddpg`: deterministic tanh actor mu, Gaussian exploration, one Q,
targets) plus, per gradient step (same batch, same pre-update parameters):

- the Lyapunov critic L_c(s, a) on the MAIN batch, Algorithm 1:
  ``delta_L = 1/N sum (b_i + gamma L_c'(s_{i+1}, mu'(s_{i+1})) - L_c(s_i, a_i))^2`` with the
  target actor mu' and target critic L_c' (a ``(1 - terminated)`` mask, truncations
  bootstrap), minimised as ``1/2 MSE``; head linear (default; GLC ``SRDDPG_V8`` safety
  critic, notes §1.9) or ``"sum_of_squares"``;
- the actor, Algorithm 1: ascent on ``1/N sum Q(s_i, mu(s_i)) - L_lambda`` i.e. loss
  ``-mean Q(s, mu(s)) + lambda Delta`` (``+mean Q`` for ``objective="cost"``), with
  ``Delta = 1/N_c sum_j [L_c(s_{j+1}, mu(s_{j+1})) - L_c(s_j, a_j) + alpha3 b_j]`` on the EDGE
  batch from D_c (gradient only through mu(s_{j+1}); critics frozen) and ``L_lambda =
  lambda Delta``;
- lambda: Algorithm 1's projected ascent ``lambda <- max(0, lambda + a_lambda L_lambda)``,
  read as a gradient step on the multiplier: ``lambda <- max(0, lambda + a_lambda Delta)``
  (d L_lambda / d lambda = Delta; the eq. (4-7) objective; the literal ``lambda (1 + a
  Delta)`` could never leave 0). Plain step (no Adam, no log space), optional upper clip
  ``lagrange_max`` (code: unclipped, the default ``inf``); its lr is not decayed;
- targets: Polyak for Q, L_c and the actor (Algorithm 1's last three lines).

Edge gating: Algorithm 1 does not say what happens before D_c has data; LSAC's rule
(thesis §4-1-2: lambda = 0 until D_c holds enough transitions, ``batch.edge_ready``) is
used: until then the Lyapunov term is absent and lambda is not updated (the reported
``train/lagrange_multiplier`` is 0).

Constants (thesis silent for LDDPG; code GLC ``SRDDPG_V8``, notes §1.9): alpha3 = 0.001,
lambda0 = 1 (the SAC family's), lambda lr 3e-4 (the actor lr), gamma 0.99, relu nets
256-128 actor / 256-256 critics, noise std 0.1.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax import optim, reduction
from lyajax.agents import common as C
from lyajax.agents import ddpg as DD
from lyajax.hparams import Traced, hparams_type, owner, traced
from lyajax.losses import lyapunov as LY
from lyajax.types import Agent, OffPolicyBatch
from lyajax.validation import check_choice, check_positive_int, check_range, check_widths

FAMILY = "off_policy"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(Traced):
    """LDDPG settings (module docstring; notes §1.9).

    Attributes:
        objective: ``"reward"`` (CMDP, maximise r) or ``"cost"`` (minimise c).
        activation: hidden activation (code: relu).
        actor_hidden: actor widths (code: 256-128).
        critic_hidden: Q widths (code: 256-256).
        lyapunov_hidden: L_c widths (code: 256-256).
        head: L_c output ``"linear"`` (code) or ``"sum_of_squares"``.
        lyapunov_features: width of the squared layer of ``"sum_of_squares"`` (16).
        lr_actor: actor lr (code: 3e-4).
        lr_critic: Q lr (code: 3e-4).
        lr_lyapunov: L_c lr (code: the critic lr 3e-4).
        lr_lagrange: a_lambda of the projected step (code: the actor lr 3e-4).
        gamma: discount of Q and L_c (code: 0.99).
        tau: target smoothing (0.005).
        noise_std: exploration noise std (GLC: 0.1).
        alpha3: decrease rate in Delta (code: 0.001).
        lagrange_init: lambda0 (1).
        lagrange_max: upper clip of lambda (code: none = ``inf``).
        group_lasso: (lambda1, lambda2) of thesis chapter 7's group lasso on the actor's
            middle layers, a proximal step after each actor step (as DDPG's,
            :mod:`lyajax.reduction`); (0, 0) = off.
    """

    objective: str = "reward"
    activation: str = "relu"
    actor_hidden: tuple[int, ...] = (256, 128)
    critic_hidden: tuple[int, ...] = (256, 256)
    lyapunov_hidden: tuple[int, ...] = (256, 256)
    head: str = "linear"
    lyapunov_features: int = 16
    lr_actor: float = traced(3e-4)
    lr_critic: float = traced(3e-4)
    lr_lyapunov: float = traced(3e-4)
    lr_lagrange: float = traced(3e-4)
    gamma: float = traced(0.99)
    tau: float = traced(0.005)
    noise_std: float = traced(0.1)
    alpha3: float = traced(0.001)
    lagrange_init: float = traced(1.0)
    lagrange_max: float = traced(math.inf)
    group_lasso: tuple[float, ...] = (0.0, 0.0)

    def __post_init__(self):
        o = owner(self)
        DD.validate_ddpg(self, o)
        reduction.check_group_lasso(o, self.group_lasso)
        check_choice(o, "head", self.head, C.LYAPUNOV_HEADS)
        check_positive_int(o, "lyapunov_features", self.lyapunov_features)
        check_widths(o, "lyapunov_hidden", self.lyapunov_hidden)
        for f in ("lr_lyapunov", "lr_lagrange"):
            check_range(o, f, getattr(self, f), 0.0, 1.0)
        check_range(o, "alpha3", self.alpha3, 0.0, None)
        if not (isinstance(self.lagrange_max, (int, float)) and self.lagrange_max > 0):
            raise ValueError(
                f"{o}.lagrange_max = {self.lagrange_max!r} is outside the allowed range (0, inf]"
            )
        hi = None if math.isinf(self.lagrange_max) else self.lagrange_max
        check_range(o, "lagrange_init", self.lagrange_init, 0.0, hi)


Hparams = hparams_type(Config)


def default_config(env_name: str, *, objective: str | None = None) -> Config:
    """Code defaults (module docstring); objective: ``common.default_objective``."""
    return Config(objective=objective or C.default_objective(env_name))


class LDDPGState(NamedTuple):
    actor: Any
    critic: Any
    lyapunov: Any
    target_actor: Any
    target_critic: Any
    target_lyapunov: Any
    lagrange: jax.Array
    opt_actor: Any
    opt_critic: Any
    opt_lyapunov: Any
    hparams: Hparams


#: The differentiated parts, in :func:`losses` and in its gradients.
LDDPGParams = C.params_type("LDDPGParams", "actor critic lyapunov")


def params_of(st: LDDPGState) -> LDDPGParams:
    """The :class:`LDDPGParams` of a state (what :func:`losses` differentiates)."""
    return C.params_of(LDDPGParams, st)


def project_multiplier(value: jax.Array, hi: jax.Array) -> jax.Array:
    """Algorithm 1's projection ``max(0, .)`` (and the optional upper clip ``hi``)."""
    return jnp.clip(value, 0.0, hi)


def losses(cfg: Config, params, st: LDDPGState, batch: OffPolicyBatch):
    """Sum of the LDDPG losses and metrics (module docstring); pure, for tests too.

    Args:
        cfg: the config.
        params: :class:`LDDPGParams`, differentiated.
        st: the agent state (targets, lambda, hparams).
        batch: main ``[B]`` and edge ``[Be]`` transitions, ``edge_ready`` ``[]``.

    Returns:
        ``(total, aux)``; ``aux["train/lyapunov_delta"]`` is the Delta of the lambda step.
    """
    actor, critic, lyap = params.actor, params.critic, params.lyapunov
    hp, tr, ed = st.hparams, batch.main, batch.edge
    l_batch = C.batched(C.lyapunov_apply, cfg.activation, cfg.head)
    mu_batch = jax.vmap(DD.actor_apply, in_axes=(None, 0, None))
    q_loss, q_pi_loss, a_next, q_pi = DD.critic_actor_terms(cfg, actor, critic, st, tr)
    next_l = l_batch(st.target_lyapunov, tr.next_obs, a_next)
    l_target = LY.lyapunov_target("value", tr.safety_cost, tr.terminated, next_l, hp.gamma)
    l_loss = LY.lyapunov_critic_loss(l_batch(lyap, tr.obs, tr.action), l_target)
    frozen = jax.lax.stop_gradient(lyap)
    l_next_e = l_batch(frozen, ed.next_obs, mu_batch(actor, ed.next_obs, cfg.activation))
    l_e = l_batch(frozen, ed.obs, ed.action)
    delta = LY.decrease_condition(l_next_e, l_e, ed.safety_cost, hp.alpha3)
    lam = batch.edge_ready.astype(jnp.float32) * st.lagrange
    pi_loss = q_pi_loss + jax.lax.stop_gradient(lam) * delta
    aux = {
        M.CRITIC_LOSS: q_loss,
        M.LYAPUNOV_LOSS: l_loss,
        M.ACTOR_LOSS: pi_loss,
        M.LYAPUNOV_DELTA: delta,
        M.LAGRANGE_MULTIPLIER: lam,
        M.ALPHA3: hp.alpha3,
        DD.Q_VALUE: q_pi,
    }
    return q_loss + l_loss + pi_loss, aux


def make(obs_size: int, action_size: int, config: Config) -> Agent:
    """Build the LDDPG agent (conventions: :mod:`lyajax.train.off_policy`)."""
    cfg = config
    tx = optim.adam()

    def init(key, hparams: Hparams | None = None) -> LDDPGState:
        hp = cfg.hparams(action_size) if hparams is None else hparams
        k_a, k_q, k_l = jax.random.split(key, 3)
        actor = DD.actor_init(k_a, obs_size, action_size, cfg.actor_hidden)
        critic = C.q_init(k_q, obs_size, action_size, cfg.critic_hidden, num=1)
        lyap = C.lyapunov_init(
            k_l, obs_size, action_size, cfg.lyapunov_hidden, cfg.head, cfg.lyapunov_features
        )
        lam = project_multiplier(hp.lagrange_init, hp.lagrange_max).astype(jnp.float32)
        networks = C.fresh_networks(tx, actor=actor, critic=critic, lyapunov=lyap)
        return LDDPGState(**networks, lagrange=lam, hparams=hp)

    def update(key, st: LDDPGState, batch: OffPolicyBatch, lr_scale=1.0):
        del key  # deterministic update
        grads, aux = jax.grad(lambda p: losses(cfg, p, st, batch), has_aux=True)(params_of(st))
        hp = st.hparams
        new = C.adam_steps(
            tx, st, grads, lr_scale, actor=hp.lr_actor, critic=hp.lr_critic, lyapunov=hp.lr_lyapunov
        )
        new["actor"], aux = reduction.actor_group_lasso(  # chapter 7, as DDPG
            new["actor"], cfg.group_lasso, hp.lr_actor * lr_scale, aux
        )
        ascent = st.lagrange + hp.lr_lagrange * aux[M.LYAPUNOV_DELTA]
        lagrange = jnp.where(
            batch.edge_ready, project_multiplier(ascent, hp.lagrange_max), st.lagrange
        )
        online = {k: new[k] for k in ("actor", "critic", "lyapunov")}
        targets = C.polyak_targets(st, hp.tau, **online)
        return st._replace(**new, **targets, lagrange=lagrange), aux

    return Agent(init=init, act=DD.make_act(cfg.activation), update=update)
