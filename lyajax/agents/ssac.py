"""SSAC, Lagrangian safe SAC with a safety Q function (thesis §4-3, eqs. 4-14, 4-15).

The CMDP baseline of the thesis. Per gradient step (same batch, same pre-update
parameters, as :mod:`lyajax.agents.lsac`, whose state, reward-SAC terms and update step it
shares):

- twin reward critics: eqs. (4-8)/(4-9), min of the twins (:mod:`lyajax.losses.sac`);
- the safety critic Q_c(s, a): ``1/2 MSE`` to ``b + gamma_s (1 - terminated) Q_c'(s', a')``,
  a' from the target actor, with ``safety_gamma`` gamma_s (notes §1.5);
- the actor, eq. (4-15): ``mean[alpha log pi(a~|s) - min_i Q_i(s, a~)] + lambda Delta`` with
  ``Delta = mean[Q_c(s, a~) - d_bar]`` on the MAIN batch (no edge buffer), a~ ~ pi(.|s) the
  same reparameterised sample (eq. 4-15 writes Q_c(s, a); the code differentiates through
  the policy sample, notes §1.5, which is what gives the constraint a policy gradient);
- lambda: eq. (4-7) form with this Delta ("updated in the same way as (4-6) and (4-7)",
  §4-3), in log space, projected to [lagrange_min, lagrange_max] after every step (no
  wind-up, :mod:`lyajax.losses.lagrangian`);
- alpha: eq. (4-6).

Choices (thesis default vs code, DESIGN.md §2):
- threshold d_bar = 0 (thesis §3-1: the safety threshold "we select to be zero"); the code
  uses 0.5 (notes §1.5): ``threshold=0.5``. With d_bar = 0 and Q_c >= 0, Delta >= 0 and
  lambda rises to its clip;
- gamma_s = 0.5 (code ``safety_gamma``, notes §1.5; the thesis does not give the discount
  of D(tau) in eq. 4-14): ``safety_gamma=0.99`` discounts like the reward;
- lambda0 = 1, clip (0, 50) (code, notes §1.5; thesis silent);
- everything else as LSAC (notes §1.5): Table 5-2 learning rates and target entropy, tanh
  256-256 (§5-3-2; code relu), gamma 0.99, tau 0.005, alpha0 1, lambda/alpha lr = actor lr.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax.agents import common as C
from lyajax.agents import lsac as LS
from lyajax.hparams import hparams_type, traced
from lyajax.losses import lagrangian as LG
from lyajax.losses import lyapunov as LY
from lyajax.losses.returns import td_target
from lyajax.types import Agent, OffPolicyBatch
from lyajax.validation import check_choice, check_range

FAMILY = "off_policy"
SAFETY_COST_LOSS = "train/safety_critic_loss"
SAFETY_VALUE = "train/safety_value"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(C.SafeSACConfig):
    """SSAC settings (module docstring; defaults: Table 5-2 CartPole column, notes §1.5).

    Attributes:
        activation: hidden activation (§5-3-2: tanh; code: relu).
        actor_hidden: actor widths (§5-3-2: 256-256).
        critic_hidden: twin Q widths (256-256).
        safety_hidden: Q_c widths (256-256, linear output).
        lr_actor: actor lr (Table 5-2: 1e-4).
        lr_critic: Q lr (3e-4).
        lr_safety: Q_c lr (code: the critic lr 3e-4).
        lr_lagrange: lambda lr (code: the actor lr 1e-4).
        lr_alpha: alpha lr (code: the actor lr 1e-4).
        decay_lagrange_lr: decay lambda's lr with the others (code: yes).
        gamma: reward discount (0.99).
        safety_gamma: discount gamma_s of Q_c (code: 0.5).
        tau: target smoothing (0.005).
        threshold: d_bar of eq. (4-15) (thesis §3-1: 0; code: 0.5).
        target_entropy: H_t (Table 5-2 CartPole: -1); ``None`` = -dim(A).
        alpha_init: alpha0 (code: 1).
        lagrange_init: lambda0 (code: 1).
        lagrange_min: lower clip of lambda (code: 0).
        lagrange_max: upper clip of lambda (code: 50).
    """

    lr_safety: float = traced(3e-4)
    safety_gamma: float = traced(0.5)
    threshold: float = traced(0.0)
    target_entropy: float | None = -1.0

    def _validate(self, o: str) -> None:
        super()._validate(o)
        check_range(o, "safety_gamma", self.safety_gamma, 0.0, 1.0, hi_open=True)
        check_range(o, "threshold", self.threshold, 0.0, None)


Hparams = hparams_type(Config)


def default_config(env_name: str, *, source: str = "thesis") -> Config:
    """Defaults for ``env_name``: Table 5-2's target entropy (as LSAC, notes §1.5).

    ``source="code"``: the GLC code (relu, threshold 0.5, H_t = -dim(A); notes §1.5).
    """
    check_choice("ssac.default_config", "source", source, ("thesis", "code"))
    row = next((v for k, v in LS.TABLE_5_2.items() if k in env_name), None)
    if source == "code":
        return Config(activation="relu", threshold=0.5, target_entropy=None)
    return Config(target_entropy=row[1] if row else None)


def losses(cfg: Config, params, st: LS.SafeSACState, key, batch: OffPolicyBatch):
    """Sum of the SSAC losses and the metrics (module docstring); pure, for tests too.

    Args:
        cfg: the config.
        params: :class:`lyajax.agents.lsac.SafeSACParams` (``safety_critic`` is Q_c).
        st: the agent state (targets, hparams).
        key: PRNG key.
        batch: only ``batch.main`` ``[B]`` is used.

    Returns:
        ``(total, aux)`` as :func:`lyajax.agents.lsac.losses`.
    """
    qc, log_alpha, log_lag = params.safety_critic, params.log_alpha, params.log_lagrange
    hp, tr, act_fn = st.hparams, batch.main, cfg.activation
    qc_batch = C.batched(C.lyapunov_apply, act_fn, "linear")
    k_targ, k_pi = jax.random.split(key)
    targ_keys = jax.random.split(k_targ, tr.obs.shape[0])
    a_next, logp_next = C.actor_sample_batch(targ_keys, st.target_actor, tr.next_obs, act_fn)
    q_loss, sac_loss, a_pi, logp, alpha = LS.reward_sac_terms(
        cfg, params, st, k_pi, tr, a_next, logp_next
    )
    next_qc = qc_batch(st.target_safety_critic, tr.next_obs, a_next)
    qc_target = td_target(tr.safety_cost, tr.terminated, next_qc, hp.safety_gamma)
    qc_loss = LY.lyapunov_critic_loss(qc_batch(qc, tr.obs, tr.action), qc_target)
    qc_pi = qc_batch(jax.lax.stop_gradient(qc), tr.obs, a_pi)
    delta = jnp.mean(qc_pi - hp.threshold)
    lam = jnp.exp(log_lag)
    pi_loss = sac_loss + jax.lax.stop_gradient(lam) * delta
    lag_loss = LG.lagrange_loss(log_lag, delta)
    t_loss = LG.temperature_loss(log_alpha, logp, hp.target_entropy)
    aux = {
        M.CRITIC_LOSS: q_loss,
        SAFETY_COST_LOSS: qc_loss,
        M.ACTOR_LOSS: pi_loss,
        M.LAGRANGE_LOSS: lag_loss,
        M.ALPHA_LOSS: t_loss,
        SAFETY_VALUE: jnp.mean(qc_pi),
        M.LAGRANGE_MULTIPLIER: lam,
        M.ALPHA: alpha,
        M.ENTROPY: -jnp.mean(logp),
    }
    return q_loss + qc_loss + pi_loss + lag_loss + t_loss, aux


def make(obs_size: int, action_size: int, config: Config) -> Agent:
    """Build the SSAC agent (conventions: :mod:`lyajax.train.off_policy`)."""
    init = functools.partial(LS.init_state, head="linear", features=1)

    def apply(cfg, tx, st, grads, lr_scale, batch):
        lr_safety, decay, ready = st.hparams.lr_safety, cfg.decay_lagrange_lr, jnp.ones((), bool)
        return LS.apply_grads(tx, st, grads, lr_scale, lr_safety, decay, ready), {}

    return C.sac_family_agent(config, obs_size, action_size, init, losses, LS.params_of, apply)
