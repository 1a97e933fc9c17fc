"""LAC, the Lyapunov-based actor-critic (thesis §4-1-1, Algorithm 2, eqs. 4-1 to 4-7).

Trained: the actor pi_theta, the Lyapunov critic L_c(s, a) (eq. 4-4 with the target of
``Config.lyapunov``: ``value`` eq. 4-5, ``cost``, or ``horizon`` N-step sums), the
temperature beta = alpha (eq. 4-6) and the multiplier lambda (eq. 4-7); target copies of
actor and L_c follow by Polyak averaging (Algorithm 2). There are no Q critics (Algorithm 2
and the code, notes §1.1/§1.2; §5-3-2's mention of a Q network is for LSAC).

One gradient step computes every loss from the same batch and the same pre-update
parameters, then applies them (the code's single ``sess.run``, notes §1.0):
- L_c: ``1/2 MSE(L_c(s, a), L_target)`` (eq. 4-4; the code's plain MSE is 2x this).
- actor: ``lambda Delta + alpha mean log pi(a~|s)``, ``Delta = mean[L_c(s', a~') - L_c(s, a)
  + alpha3 c]``, a~' a fresh sample at s' from the current actor (eq. 4-1, notes §1.2).
- lambda: log space, loss ``-log lambda Delta`` (eq. 4-7), then ``log lambda`` itself is
  clipped so lambda stays in [0, 1] (thesis §5-6-1) - no wind-up, see
  :mod:`lyajax.losses.lagrangian`. Its learning rate is NOT decayed (HAN code, notes §1.2;
  thesis silent); ``decay_lagrange_lr=True`` decays it like the others (GLC code).
- alpha: eq. (4-6) in log space, learning rate = ``lr_alpha`` (code: the decayed actor lr).

Choices (thesis default vs code, DESIGN.md §2): activation tanh (§5-3-2) vs relu (code);
widths 256-256 (§5-3-2) vs 64-64 (HAN); Lyapunov head sum of squares of a 16-unit ReLU
layer (LAC paper / HAN, the default here) vs linear (GLC); gamma 0.99 (Table 5-3) vs
0.995 (code); alpha3 from Table 5-3 (CartPole 1.0 value / 0.8 cost); lambda0 = 1 (code),
alpha0 = 1 (GLC code; HAN uses 2); a' for the value target from the target actor (code).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax import reduction
from lyajax.agents import common as C
from lyajax.hparams import hparams_type, traced
from lyajax.losses import lagrangian as LG
from lyajax.losses import lyapunov as LY
from lyajax.types import Agent, OffPolicyBatch
from lyajax.validation import check_choice, check_positive_int

FAMILY = "off_policy"

# Table 5-3 (LAC, MDP tasks): (target entropy, alpha3 value, alpha3 cost)
TABLE_5_3 = {
    "quadrotor": (-6.0, 0.1, 0.2),
    "cartpole": (-1.0, 1.0, 0.8),
    "fetch": (-4.0, 1.0, 0.1),
    "car": (-1.0, 0.8, 0.5),
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(C.MultiplierSACConfig):
    """LAC settings (defaults: Table 5-3 CartPole column, §5-3-2, notes §1.0-1.2).

    Attributes:
        lyapunov: L_target: ``"value"`` (eq. 4-5), ``"cost"`` or ``"horizon"`` (N-step sum).
        horizon: N of ``"horizon"`` (LAC paper table: 5); the trainer's
            ``OffPolicyConfig.horizon`` must equal it.
        head: ``"sum_of_squares"`` (LAC paper) or ``"linear"`` (GLC code).
        activation: hidden activation (§5-3-2: tanh; code: relu).
        actor_hidden: actor widths (§5-3-2: 256-256).
        lyapunov_hidden: L_c hidden widths (§5-3-2: 256-256).
        lyapunov_features: width of the squared ReLU layer (LAC paper: 16).
        lr_actor: actor lr (Table 5-3: 1e-4).
        lr_lyapunov: L_c lr (Table 5-3: 3e-4).
        lr_lagrange: lambda lr (code: 1e-4; thesis silent).
        lr_alpha: alpha lr (code: the actor lr, 1e-4).
        decay_lagrange_lr: decay the lambda lr too (GLC) instead of keeping it (HAN).
        gamma: discount of the value target (Table 5-3: 0.99; code 0.995).
        tau: target smoothing (Table 5-3: 0.005).
        alpha3: decrease rate in Delta (Table 5-3); must be in [0, 1) for ``"cost"`` (§5-5).
        target_entropy: H_t (Table 5-3); ``None`` = -dim(A).
        alpha_init: alpha0 (GLC code: 1).
        lagrange_init: lambda0 (code: 1).
        lagrange_min: lower clip of lambda (thesis §5-6-1: 0).
        lagrange_max: upper clip of lambda (thesis §5-6-1: 1).
        group_lasso: (lambda1, lambda2) of thesis chapter 7's group lasso on the actor's
            middle layers, a proximal step after each actor step (as DDPG's,
            :mod:`lyajax.reduction`); (0, 0) = off.
    """

    lyapunov: str = "value"
    horizon: int = 5
    head: str = "sum_of_squares"
    actor_hidden: tuple[int, ...] = (256, 256)
    lyapunov_hidden: tuple[int, ...] = (256, 256)
    lyapunov_features: int = 16
    lr_lyapunov: float = traced(3e-4)
    decay_lagrange_lr: bool = False
    alpha3: float = traced(1.0)
    lagrange_max: float = 1.0
    group_lasso: tuple[float, ...] = (0.0, 0.0)

    def _validate(self, o: str) -> None:
        super()._validate(o)
        reduction.check_group_lasso(o, self.group_lasso)
        check_choice(o, "lyapunov", self.lyapunov, LY.LYAPUNOV_KINDS)
        check_choice(o, "head", self.head, C.LYAPUNOV_HEADS)
        check_positive_int(o, "horizon", self.horizon)
        check_positive_int(o, "lyapunov_features", self.lyapunov_features)
        C.check_alpha3(o, self.alpha3, self.lyapunov)


Hparams = hparams_type(Config)


def default_config(env_name: str, *, lyapunov: str = "value", source: str = "thesis") -> Config:
    """Table 5-3 defaults for ``env_name`` (target entropy, alpha3 by Lyapunov choice).

    Envs outside Table 5-3 get the CartPole alpha3 and H_t = -dim(A). ``source="code"``
    switches to the HAN code's network and discount (relu, actor 64-64, L 64-64-16,
    gamma 0.995, alpha0 2; notes §1.2), keeping Table 5-3's alpha3.
    """
    check_choice("lac.default_config", "source", source, ("thesis", "code"))
    row = next((v for k, v in TABLE_5_3.items() if k in env_name), None)
    ent, a3_value, a3_cost = row if row else (None, 1.0, 0.8)
    alpha3 = a3_cost if lyapunov == "cost" else a3_value
    kw: dict = dict(lyapunov=lyapunov, alpha3=alpha3, target_entropy=ent)
    if source == "code":
        kw.update(activation="relu", actor_hidden=(64, 64), lyapunov_hidden=(64, 64))
        kw.update(gamma=0.995, alpha_init=2.0)
    return Config(**kw)


LACState = C.state_type("LACState", "actor lyapunov", "log_alpha log_lagrange")


def init_state(key, obs_size: int, action_size: int, cfg: Config, hp, tx) -> LACState:
    """Fresh LAC state: actor and L_c, target copies, log alpha0 / log lambda0, Adam states."""
    k_a, k_l = jax.random.split(key)
    actor = C.actor_init(k_a, obs_size, action_size, cfg.actor_hidden)
    lyap = C.lyapunov_init(
        k_l, obs_size, action_size, cfg.lyapunov_hidden, cfg.head, cfg.lyapunov_features
    )
    return LACState(
        **C.fresh_networks(tx, actor=actor, lyapunov=lyap),
        **C.fresh_log_alpha_lagrange(tx, hp),
        hparams=hp,
    )


#: The differentiated parts, in :func:`losses` and in its gradients.
LACParams = C.params_type("LACParams", "actor lyapunov log_alpha log_lagrange")
params_of = C.params_getter(LACParams)


def critic_target(cfg: Config, st: LACState, key, tr, horizon_cost) -> jax.Array:
    """``[B]`` L_target of ``cfg.lyapunov`` (eq. 4-5 with a' from the target actor, the
    cost, or the N-step ``horizon_cost``), from the target networks (no gradient)."""
    next_l = None
    if cfg.lyapunov == "value":
        keys = jax.random.split(key, tr.obs.shape[0])
        a_t, _ = C.actor_sample_batch(keys, st.target_actor, tr.next_obs, cfg.activation)
        next_l = C.batched(C.lyapunov_apply, cfg.activation, cfg.head)(
            st.target_lyapunov, tr.next_obs, a_t
        )
    return LY.lyapunov_target(
        cfg.lyapunov, tr.cost, tr.terminated, next_l, st.hparams.gamma, horizon_cost
    )


def losses(cfg: Config, params, st: LACState, key, batch: OffPolicyBatch):
    """Sum of the LAC losses and the metrics (module docstring); pure, for tests too.

    ``params`` (:class:`LACParams`) are differentiated, ``st`` gives the targets and
    hparams; ``batch`` holds the ``main`` ``[B]`` transitions and ``horizon_cost`` ``[B]``
    (or ``None``). Returns ``(total, aux)``: each loss reaches only its own parameters
    (explicit stop-gradients), so the gradient of the sum holds each part's own gradient.
    """
    actor, lyap = params.actor, params.lyapunov
    log_alpha, log_lag = params.log_alpha, params.log_lagrange
    hp, tr, act_fn = st.hparams, batch.main, cfg.activation
    l_batch = C.batched(C.lyapunov_apply, act_fn, cfg.head)
    bsz = tr.obs.shape[0]
    k_targ, k_next, k_pi = jax.random.split(key, 3)
    target = critic_target(cfg, st, k_targ, tr, batch.horizon_cost)
    l_sa = l_batch(lyap, tr.obs, tr.action)
    l_loss = LY.lyapunov_critic_loss(l_sa, target)
    frozen = jax.lax.stop_gradient(lyap)
    a_next, _ = C.actor_sample_batch(jax.random.split(k_next, bsz), actor, tr.next_obs, act_fn)
    l_next = l_batch(frozen, tr.next_obs, a_next)
    delta = LY.decrease_condition(l_next, l_sa, tr.cost, hp.alpha3)
    _, logp = C.actor_sample_batch(jax.random.split(k_pi, bsz), actor, tr.obs, act_fn)
    alpha, lam = jnp.exp(log_alpha), jnp.exp(log_lag)
    pi_loss = LY.lac_actor_loss(lam, delta, alpha, logp)
    lag_loss = LG.lagrange_loss(log_lag, delta)
    t_loss = LG.temperature_loss(log_alpha, logp, hp.target_entropy)
    aux = {
        M.LYAPUNOV_LOSS: l_loss,
        **C.lyapunov_actor_metrics(pi_loss, lag_loss, t_loss, delta, lam, alpha, hp.alpha3, logp),
    }
    return l_loss + pi_loss + lag_loss + t_loss, aux


def apply_grads(
    cfg: Config, tx, st: LACState, grads: LACParams, lr_scale, batch=None
) -> tuple[LACState, dict]:
    """One Adam step of every part (lambda's lr decayed only if ``cfg.decay_lagrange_lr``),
    the group-lasso proximal step of the actor (``cfg.group_lasso``; nothing at
    ``(0, 0)``), the projection of log lambda, then Polyak targets of actor and L_c
    (Algorithm 2).

    Returns:
        ``(state, metrics)``: the compression metrics of :mod:`lyajax.reduction` when the
        group lasso is on, else ``{}``.
    """
    hp = st.hparams
    new = C.adam_steps(
        tx, st, grads, lr_scale, actor=hp.lr_actor, lyapunov=hp.lr_lyapunov, log_alpha=hp.lr_alpha
    )
    new["actor"], extra = reduction.actor_group_lasso(
        new["actor"], cfg.group_lasso, hp.lr_actor * lr_scale, {}
    )
    decay = cfg.decay_lagrange_lr
    log_lag, opt_m = C.lagrange_step(
        tx, st.opt_lagrange, st.log_lagrange, grads.log_lagrange, hp, lr_scale, decay
    )
    targets = C.polyak_targets(st, hp.tau, actor=new["actor"], lyapunov=new["lyapunov"])
    return st._replace(**new, **targets, log_lagrange=log_lag, opt_lagrange=opt_m), extra


def make(obs_size: int, action_size: int, config: Config) -> Agent:
    """Build the LAC agent (conventions: :mod:`lyajax.train.off_policy`)."""
    return C.sac_family_agent(
        config, obs_size, action_size, init_state, losses, params_of, apply_grads
    )
