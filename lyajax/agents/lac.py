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
layer (LAC paper / HAN, the issue's default) vs linear (GLC); gamma 0.99 (Table 5-3) vs
0.995 (code); alpha3 from Table 5-3 (CartPole 1.0 value / 0.8 cost); lambda0 = 1 (code),
alpha0 = 1 (GLC code; HAN uses 2); a' for the value target from the target actor (code).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax import optim
from lyajax.agents import common as C
from lyajax.losses import lagrangian as LG
from lyajax.losses import lyapunov as LY
from lyajax.train import metrics as M
from lyajax.train.config import check_choice, check_positive_int, check_range
from lyajax.types import Agent, OffPolicyBatch

FAMILY = "off_policy"

# Table 5-3 (LAC, MDP tasks): (target entropy, alpha3 value, alpha3 cost)
TABLE_5_3 = {
    "quadrotor": (-6.0, 0.1, 0.2),
    "cartpole": (-1.0, 1.0, 0.8),
    "fetch": (-4.0, 1.0, 0.1),
    "car": (-1.0, 0.8, 0.5),
}


class Hparams(NamedTuple):
    """Sweepable float32 scalars (DESIGN.md §4)."""

    lr_actor: jax.Array
    lr_lyapunov: jax.Array
    lr_lagrange: jax.Array
    lr_alpha: jax.Array
    gamma: jax.Array
    tau: jax.Array
    alpha3: jax.Array
    target_entropy: jax.Array
    alpha_init: jax.Array
    lagrange_init: jax.Array
    lagrange_min: jax.Array
    lagrange_max: jax.Array


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config:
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
    """

    lyapunov: str = "value"
    horizon: int = 5
    head: str = "sum_of_squares"
    activation: str = "tanh"
    actor_hidden: tuple[int, ...] = (256, 256)
    lyapunov_hidden: tuple[int, ...] = (256, 256)
    lyapunov_features: int = 16
    lr_actor: float = 1e-4
    lr_lyapunov: float = 3e-4
    lr_lagrange: float = 1e-4
    lr_alpha: float = 1e-4
    decay_lagrange_lr: bool = False
    gamma: float = 0.99
    tau: float = 0.005
    alpha3: float = 1.0
    target_entropy: float | None = None
    alpha_init: float = 1.0
    lagrange_init: float = 1.0
    lagrange_min: float = 0.0
    lagrange_max: float = 1.0

    def __post_init__(self):
        o = "LACConfig"
        check_choice(o, "lyapunov", self.lyapunov, LY.LYAPUNOV_KINDS)
        check_choice(o, "head", self.head, C.LYAPUNOV_HEADS)
        check_choice(o, "activation", self.activation, ("tanh", "relu", "elu"))
        check_positive_int(o, "horizon", self.horizon)
        check_positive_int(o, "lyapunov_features", self.lyapunov_features)
        for f in ("lr_actor", "lr_lyapunov", "lr_lagrange", "lr_alpha"):
            check_range(o, f, getattr(self, f), 0.0, 1.0)
        check_range(o, "gamma", self.gamma, 0.0, 1.0, hi_open=True)
        check_range(o, "tau", self.tau, 0.0, 1.0, lo_open=True)
        if self.lyapunov == "cost":
            check_range(o, "alpha3", self.alpha3, 0.0, 1.0, hi_open=True)
        else:
            check_range(o, "alpha3", self.alpha3, 0.0, None)
        check_range(o, "alpha_init", self.alpha_init, 0.0, None, lo_open=True)
        check_range(o, "lagrange_min", self.lagrange_min, 0.0, None)
        check_range(o, "lagrange_max", self.lagrange_max, self.lagrange_min, None, lo_open=True)
        check_range(o, "lagrange_init", self.lagrange_init, self.lagrange_min, self.lagrange_max)
        if self.target_entropy is not None:
            check_range(o, "target_entropy", self.target_entropy)
        for f in ("actor_hidden", "lyapunov_hidden"):
            widths = getattr(self, f)
            if not widths or any(int(h) < 1 for h in widths):
                raise ValueError(f"{o}.{f} = {widths!r} must be non-empty widths >= 1")

    def hparams(self, action_size: int | None = None) -> Hparams:
        """The sweepable part as float32 scalars (``target_entropy=None`` -> -action_size)."""
        ent = self.target_entropy
        if ent is None:
            if action_size is None:
                raise ValueError("LACConfig.hparams: target_entropy is None; pass action_size")
            ent = -float(action_size)
        vals = (
            self.lr_actor, self.lr_lyapunov, self.lr_lagrange, self.lr_alpha, self.gamma,
            self.tau, self.alpha3, ent, self.alpha_init, self.lagrange_init,
            self.lagrange_min, self.lagrange_max,
        )  # fmt: skip
        return Hparams(*(jnp.asarray(v, jnp.float32) for v in vals))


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


class LACState(NamedTuple):
    actor: Any
    lyapunov: Any
    target_actor: Any
    target_lyapunov: Any
    log_alpha: jax.Array
    log_lagrange: jax.Array
    opt_actor: Any
    opt_lyapunov: Any
    opt_alpha: Any
    opt_lagrange: Any
    hparams: Hparams


def make(obs_size: int, action_size: int, config: Config) -> Agent:
    """Build the LAC agent (conventions: :mod:`lyajax.train.off_policy`)."""
    cfg, act_fn = config, config.activation
    tx = optim.adam()
    l_batch = C.batched(C.lyapunov_apply, act_fn, cfg.head)
    sample = jax.vmap(C.actor_sample, in_axes=(0, None, 0, None))

    def init(key, hparams: Hparams | None = None) -> LACState:
        hp = cfg.hparams(action_size) if hparams is None else hparams
        k_a, k_l = jax.random.split(key)
        actor = C.actor_init(k_a, obs_size, action_size, cfg.actor_hidden)
        lyap = C.lyapunov_init(
            k_l, obs_size, action_size, cfg.lyapunov_hidden, cfg.head, cfg.lyapunov_features
        )
        log_alpha = jnp.log(hp.alpha_init).astype(jnp.float32)
        log_lag = LG.project_log_multiplier(
            jnp.log(jnp.maximum(hp.lagrange_init, LG.LOG_FLOOR_VALUE)),
            hp.lagrange_min,
            hp.lagrange_max,
        ).astype(jnp.float32)
        return LACState(
            actor, lyap, actor, lyap, log_alpha, log_lag,
            tx.init(actor), tx.init(lyap), tx.init(log_alpha), tx.init(log_lag), hp,
        )  # fmt: skip

    def losses(params, st: LACState, key, batch: OffPolicyBatch):
        actor, lyap, log_alpha, log_lag = params
        hp, tr = st.hparams, batch.main
        bsz = tr.obs.shape[0]
        k_targ, k_next, k_pi = jax.random.split(key, 3)
        next_l = None
        if cfg.lyapunov == "value":
            a_t, _ = sample(jax.random.split(k_targ, bsz), st.target_actor, tr.next_obs, act_fn)
            next_l = l_batch(st.target_lyapunov, tr.next_obs, a_t)
        target = LY.lyapunov_target(
            cfg.lyapunov, tr.cost, tr.terminated, next_l, hp.gamma, batch.horizon_cost
        )
        l_sa = l_batch(lyap, tr.obs, tr.action)
        l_loss = LY.lyapunov_critic_loss(l_sa, target)
        frozen = jax.lax.stop_gradient(lyap)
        a_next, _ = sample(jax.random.split(k_next, bsz), actor, tr.next_obs, act_fn)
        delta = LY.lyapunov_delta(l_batch(frozen, tr.next_obs, a_next), l_sa, tr.cost, hp.alpha3)
        _, logp = sample(jax.random.split(k_pi, bsz), actor, tr.obs, act_fn)
        alpha, lam = jnp.exp(log_alpha), jnp.exp(log_lag)
        pi_loss = LY.lac_actor_loss(lam, delta, alpha, logp)
        lag_loss = LG.lagrange_loss(log_lag, delta)
        t_loss = LG.temperature_loss(log_alpha, logp, hp.target_entropy)
        aux = {
            M.LYAPUNOV_LOSS: l_loss, M.ACTOR_LOSS: pi_loss, M.LAGRANGE_LOSS: lag_loss,
            M.ALPHA_LOSS: t_loss, M.LYAPUNOV_DELTA: delta, M.LAGRANGE_MULTIPLIER: lam,
            M.ALPHA: alpha, M.ALPHA3: hp.alpha3, M.ENTROPY: -jnp.mean(logp),
        }  # fmt: skip
        # Each loss reaches only its own parameters (explicit stop-gradients above), so
        # the gradient of the sum is the tuple of the separate gradients.
        return l_loss + pi_loss + lag_loss + t_loss, aux

    def update(key, st: LACState, batch: OffPolicyBatch, lr_scale=1.0):
        params = (st.actor, st.lyapunov, st.log_alpha, st.log_lagrange)
        g, aux = jax.grad(losses, has_aux=True)(params, st, key, batch)
        hp = st.hparams
        lag_scale = lr_scale if cfg.decay_lagrange_lr else 1.0
        actor, opt_a = optim.apply(tx, st.opt_actor, st.actor, g[0], hp.lr_actor * lr_scale)
        lyap, opt_l = optim.apply(tx, st.opt_lyapunov, st.lyapunov, g[1], hp.lr_lyapunov * lr_scale)
        log_alpha, opt_t = optim.apply(tx, st.opt_alpha, st.log_alpha, g[2], hp.lr_alpha * lr_scale)
        log_lag, opt_m = optim.apply(tx, st.opt_lagrange, st.log_lagrange, g[3],
                                     hp.lr_lagrange * lag_scale)  # fmt: skip
        log_lag = LG.project_log_multiplier(log_lag, hp.lagrange_min, hp.lagrange_max)
        st = st._replace(
            actor=actor, lyapunov=lyap, log_alpha=log_alpha, log_lagrange=log_lag,
            target_actor=C.soft_update(st.target_actor, actor, hp.tau),
            target_lyapunov=C.soft_update(st.target_lyapunov, lyap, hp.tau),
            opt_actor=opt_a, opt_lyapunov=opt_l, opt_alpha=opt_t, opt_lagrange=opt_m,
        )  # fmt: skip
        return st, aux

    return Agent(init=init, act=C.make_act(act_fn), update=update)
