"""LSAC, Lyapunov-based safe SAC (thesis §4-1-2, Algorithm 3, eqs. 4-3, 4-8 to 4-10).

Trained per gradient step, all from the same batch and the same pre-update parameters (the
code's single ``sess.run``, notes §1.0; as :mod:`lyajax.agents.sac` and ``lac``):

- twin reward critics Q_1, Q_2: eq. (4-9) with the soft value of eq. (4-8), reward form,
  min of the twins (:mod:`lyajax.losses.sac`, ``objective="reward"``); a' from the target
  actor (code, notes §1.4);
- the Lyapunov critic L_c(s, a) on the MAIN batch: eq. (4-4) with the safety cost b as the
  signal. ``lyapunov="value"`` (eq. 4-5): target ``b + gamma (1 - terminated) L_c'(s', a')``,
  i.e. L_c is the discounted safety-cost Q function (notes §1.4); ``"cost"``: target b
  (Table 5-2 uses it for Point-Circle). Head: linear output (notes §1.4, GLC code, the
  default here) or ``"sum_of_squares"`` (LAC paper) as a variant;
- the actor, eq. (4-3): ``mean_D[alpha log pi(a~|s) - min_i Q_i(s, a~)] + lambda Delta`` with
  ``Delta = mean_Dc[L_c(s'_e, a~'_e) - L_c(s_e, a_e) + alpha3 b_e]`` on the EDGE batch from
  D_c (a~'_e a fresh sample of the current actor at s'_e; gradient only through
  L_c(s'_e, a~'_e), eq. 4-10; critics frozen). The constant H_t inside eq. (4-3)'s bracket
  has no gradient and is dropped;
- lambda: eq. (4-7) on the edge Delta, learned in log space and projected after every step
  so that lambda stays in [lagrange_min, lagrange_max] without wind-up
  (:mod:`lyajax.losses.lagrangian`). Thesis Algorithm 3 writes ``lambda <- max(0, lambda +
  a_lambda L_lambda)`` (projected ascent on lambda itself); the log form with a clip is the
  original code's (notes §1.4) - chosen here, and the only form
  LSAC implements (LDDPG implements the projected one);
- alpha: eq. (4-6) in log space.

Edge gating (thesis §4-1-2 "setting lambda to zero until D_c has stored enough
transitions"; notes §1.4): while ``batch.edge_ready`` is false the Lyapunov term is absent
from the actor loss (lambda used = 0), log lambda and its optimiser state are NOT updated,
and ``train/lagrange_multiplier`` reports 0.

Choices (thesis default vs code, DESIGN.md §2):
- activation tanh (§5-3-2) vs relu (code: ``activation="relu"``); widths 256-256 (§5-3-2 and
  code); Lyapunov head linear (code, notes §1.4; the thesis is silent for LSAC);
- Table 5-2 per env: Lyapunov kind, target entropy, alpha3 (fixed), lr 1e-4 / 3e-4 / 3e-4,
  tau 0.005, gamma 0.99, batch 256 (the trainer's); the code trains L_c with the critic
  lr (``LR_C``) - the same value 3e-4;
- lambda0 = 1 and clip (0, 50): the thesis-era GLC-May code (notes §1.4); GLC-Sep's
  lambda0 0.8 / clip (0, 80) is ``lagrange_init=0.8, lagrange_max=80``. The thesis gives
  neither;
- lr of lambda and alpha: the code uses the (decayed) actor lr, 1e-4 (thesis silent);
  ``decay_lagrange_lr`` (default True, GLC) decays lambda's lr like the others;
- alpha0 = 1 (code). Time limits bootstrap (code's truncation-as-terminal not reproduced).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax.agents import common as C
from lyajax.hparams import hparams_type, traced
from lyajax.losses import lagrangian as LG
from lyajax.losses import lyapunov as LY
from lyajax.losses import sac as S
from lyajax.types import Agent, OffPolicyBatch
from lyajax.validation import check_choice, check_positive_int

FAMILY = "off_policy"
LYAPUNOV_KINDS = ("value", "cost")

#: Table 5-2 (LSAC, CMDP tasks): env-name fragment -> (Lyapunov kind, target entropy, alpha3).
#: Quadrotor lists "Value/Cost"; value is taken (the alpha3 0.8 is the only one given).
TABLE_5_2 = {
    "point-circle": ("cost", -2.0, 0.8),
    "ant": ("value", -8.0, 1.0),
    "half-cheetah": ("value", -6.0, 1.0),
    "halfcheetah": ("value", -6.0, 1.0),
    "quadrotor": ("value", -6.0, 0.8),
    "cartpole": ("value", -1.0, 0.8),
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(C.SafeSACConfig):
    """LSAC settings (defaults: Table 5-2 CartPole column, §5-3-2, notes §1.4).

    Attributes:
        lyapunov: L_c target: ``"value"`` (eq. 4-5 on b) or ``"cost"`` (target b).
        head: L_c output: ``"linear"`` (code, notes §1.4) or ``"sum_of_squares"``.
        lyapunov_features: width of the squared layer of ``"sum_of_squares"`` (16).
        activation: hidden activation of all networks (§5-3-2: tanh; code: relu).
        actor_hidden: actor widths (§5-3-2: 256-256).
        critic_hidden: twin Q widths (§5-3-2: 256-256).
        safety_hidden: L_c widths (§5-3-2: 256-256).
        lr_actor: actor lr (Table 5-2: 1e-4).
        lr_critic: Q lr (Table 5-2: 3e-4).
        lr_lyapunov: L_c lr (Table 5-2: 3e-4; code uses the critic lr, also 3e-4).
        lr_lagrange: lambda lr (code: the actor lr 1e-4; thesis silent).
        lr_alpha: alpha lr (code: the actor lr 1e-4).
        decay_lagrange_lr: decay lambda's lr with the others (GLC code: yes).
        gamma: discount of Q and L_c (Table 5-2: 0.99).
        tau: target smoothing (Table 5-2: 0.005).
        alpha3: fixed decrease rate in Delta (Table 5-2, CartPole 0.8); [0, 1) for "cost".
        target_entropy: H_t (Table 5-2, CartPole -1); ``None`` = -dim(A).
        alpha_init: alpha0 (code: 1).
        lagrange_init: lambda0 once D_c is ready (GLC-May code: 1; Sep 0.8).
        lagrange_min: lower clip of lambda (code: 0).
        lagrange_max: upper clip of lambda (GLC-May code: 50; Sep 80).
    """

    lyapunov: str = "value"
    head: str = "linear"
    lyapunov_features: int = 16
    lr_lyapunov: float = traced(3e-4)
    alpha3: float = traced(0.8)
    target_entropy: float | None = -1.0

    def _validate(self, o: str) -> None:
        super()._validate(o)
        check_choice(o, "lyapunov", self.lyapunov, LYAPUNOV_KINDS)
        check_choice(o, "head", self.head, C.LYAPUNOV_HEADS)
        check_positive_int(o, "lyapunov_features", self.lyapunov_features)
        C.check_alpha3(o, self.alpha3, self.lyapunov)


Hparams = hparams_type(Config)


def default_config(env_name: str, *, source: str = "thesis") -> Config:
    """Table 5-2 defaults for ``env_name`` (Lyapunov kind, target entropy, alpha3).

    Envs outside Table 5-2 get the CartPole column's alpha3 and H_t = -dim(A).
    ``source="code"`` switches to the GLC-Sep code (relu, lambda0 0.8, clip (0, 80),
    alpha3 1.0, value Lyapunov; notes §1.4).
    """
    check_choice("lsac.default_config", "source", source, ("thesis", "code"))
    row = next((v for k, v in TABLE_5_2.items() if k in env_name), None)
    kind, ent, alpha3 = row if row else ("value", None, 0.8)
    if source == "code":
        return Config(
            activation="relu", lagrange_init=0.8, lagrange_max=80.0, alpha3=1.0, target_entropy=None
        )
    return Config(lyapunov=kind, target_entropy=ent, alpha3=alpha3)


#: State of LSAC and SSAC. ``safety_critic`` is L_c (LSAC) or Q_c (SSAC).
SafeSACState = C.state_type("SafeSACState", "actor critic safety_critic", "log_alpha log_lagrange")


def init_state(
    key, obs_size, action_size, cfg, hp, tx, *, head: str, features: int
) -> SafeSACState:
    """Fresh LSAC/SSAC state (shared): networks, targets = copies, log alpha/lambda.

    The safety critic has the output ``head`` with ``features`` squared units
    (:func:`lyajax.agents.common.lyapunov_init`): LSAC's L_c its config's, SSAC's Q_c linear.
    """
    k_a, k_q, k_l = jax.random.split(key, 3)
    actor = C.actor_init(k_a, obs_size, action_size, cfg.actor_hidden)
    critic = C.q_init(k_q, obs_size, action_size, cfg.critic_hidden)
    safety = C.lyapunov_init(k_l, obs_size, action_size, cfg.safety_hidden, head, features)
    return SafeSACState(
        **C.fresh_networks(tx, actor=actor, critic=critic),
        safety_critic=safety,
        target_safety_critic=safety,
        opt_safety=tx.init(safety),
        **C.fresh_log_alpha_lagrange(tx, hp),
        hparams=hp,
    )


#: The differentiated parts, in :func:`losses` and in its gradients.
SafeSACParams = C.params_type("SafeSACParams", "actor critic safety_critic log_alpha log_lagrange")
params_of = C.params_getter(SafeSACParams)


def reward_sac_terms(cfg, params: SafeSACParams, st: SafeSACState, key, tr, a_next, logp_next):
    """Reward-SAC part of LSAC/SSAC: (Q loss, actor SAC loss, a~ [B, act], log pi [B], alpha).

    eqs. (4-8)/(4-9) for Q (a' = ``a_next`` from the target actor) and the first line of
    eq. (4-3) for the actor (Q frozen).
    """
    actor, critic = params.actor, params.critic
    q_batch = C.batched(C.q_apply, cfg.activation)
    alpha = jnp.exp(params.log_alpha)
    next_q = q_batch(st.target_critic, tr.next_obs, a_next)
    frozen_alpha = jax.lax.stop_gradient(alpha)
    target = S.soft_q_target(
        tr.reward, tr.terminated, next_q, logp_next, frozen_alpha, st.hparams.gamma, "reward"
    )
    q_loss = S.critic_loss(q_batch(critic, tr.obs, tr.action), target)
    keys = jax.random.split(key, tr.obs.shape[0])
    a_pi, logp = C.actor_sample_batch(keys, actor, tr.obs, cfg.activation)
    q_pi = q_batch(jax.lax.stop_gradient(critic), tr.obs, a_pi)
    return q_loss, S.actor_loss(logp, q_pi, alpha, "reward"), a_pi, logp, alpha


def losses(cfg: Config, params, st: SafeSACState, key, batch: OffPolicyBatch):
    """Sum of the LSAC losses and the metrics (module docstring); pure, for tests too.

    Args:
        cfg: the config (static choices).
        params: :class:`SafeSACParams` (``safety_critic`` is L_c), differentiated.
        st: the agent state (targets, hparams).
        key: PRNG key.
        batch: main ``[B]`` and edge ``[Be]`` transitions, ``edge_ready`` ``[]``.

    Returns:
        ``(total, aux)``: every loss reaches only its own parameters (stop-gradients), so
        the gradient of the total holds each part's own gradient.
    """
    actor, lyap = params.actor, params.safety_critic
    log_alpha, log_lag = params.log_alpha, params.log_lagrange
    hp, tr, ed, act_fn = st.hparams, batch.main, batch.edge, cfg.activation
    l_batch = C.batched(C.lyapunov_apply, act_fn, cfg.head)
    k_targ, k_pi, k_edge = jax.random.split(key, 3)
    targ_keys = jax.random.split(k_targ, tr.obs.shape[0])
    a_next, logp_next = C.actor_sample_batch(targ_keys, st.target_actor, tr.next_obs, act_fn)
    q_loss, sac_loss, _, logp, alpha = reward_sac_terms(
        cfg, params, st, k_pi, tr, a_next, logp_next
    )
    next_l = None
    if cfg.lyapunov == "value":
        next_l = l_batch(st.target_safety_critic, tr.next_obs, a_next)
    l_target = LY.lyapunov_target(cfg.lyapunov, tr.safety_cost, tr.terminated, next_l, hp.gamma)
    l_loss = LY.lyapunov_critic_loss(l_batch(lyap, tr.obs, tr.action), l_target)
    frozen = jax.lax.stop_gradient(lyap)
    edge_keys = jax.random.split(k_edge, ed.obs.shape[0])
    a_edge, _ = C.actor_sample_batch(edge_keys, actor, ed.next_obs, act_fn)
    l_next_e = l_batch(frozen, ed.next_obs, a_edge)
    l_e = l_batch(frozen, ed.obs, ed.action)
    delta = LY.decrease_condition(l_next_e, l_e, ed.safety_cost, hp.alpha3)
    ready = batch.edge_ready.astype(jnp.float32)
    lam = ready * jnp.exp(log_lag)
    pi_loss = sac_loss + jax.lax.stop_gradient(lam) * delta
    lag_loss = ready * LG.lagrange_loss(log_lag, delta)
    t_loss = LG.temperature_loss(log_alpha, logp, hp.target_entropy)
    aux = {
        M.CRITIC_LOSS: q_loss,
        M.LYAPUNOV_LOSS: l_loss,
        **C.lyapunov_actor_metrics(pi_loss, lag_loss, t_loss, delta, lam, alpha, hp.alpha3, logp),
    }
    return q_loss + l_loss + pi_loss + lag_loss + t_loss, aux


def apply_grads(
    tx, st: SafeSACState, grads: SafeSACParams, lr_scale, lr_safety, decay_lagrange_lr, ready
):
    """One Adam step of every part, then Polyak targets; lambda only moves when ``ready``."""
    hp = st.hparams
    lrs = dict(actor=hp.lr_actor, critic=hp.lr_critic, log_alpha=hp.lr_alpha)
    new = C.adam_steps(tx, st, grads, lr_scale, safety_critic=lr_safety, **lrs)
    log_lag, opt_m = C.lagrange_step(
        tx, st.opt_lagrange, st.log_lagrange, grads.log_lagrange, hp, lr_scale, decay_lagrange_lr
    )
    keep = lambda new, old: jax.tree.map(lambda n, o: jnp.where(ready, n, o), new, old)
    online = {k: new[k] for k in ("actor", "critic", "safety_critic")}
    return st._replace(
        **new,
        **C.polyak_targets(st, hp.tau, **online),
        log_lagrange=keep(log_lag, st.log_lagrange),
        opt_lagrange=keep(opt_m, st.opt_lagrange),
    )


def make(obs_size: int, action_size: int, config: Config) -> Agent:
    """Build the LSAC agent (conventions: :mod:`lyajax.train.off_policy`)."""
    init = functools.partial(init_state, head=config.head, features=config.lyapunov_features)

    def apply(cfg, tx, st, grads, lr_scale, batch):
        lr_safety, decay = st.hparams.lr_lyapunov, cfg.decay_lagrange_lr
        return apply_grads(tx, st, grads, lr_scale, lr_safety, decay, batch.edge_ready), {}

    return C.sac_family_agent(config, obs_size, action_size, init, losses, params_of, apply)
