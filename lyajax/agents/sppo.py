"""SPPO: Lagrangian safe PPO, the thesis's on-policy safe baseline (§4-3, eq. 4-16).

Thesis eq. (4-16): ``L(pi, lambda) = E[J_clip(s, a) + lambda (r(theta) A_c(s, a) + D(tau) -
d_bar)]`` - here minimised over the policy as ``-J_clip + lambda r(theta) A_c`` (J_clip
is maximised, the safety term is a cost) and ascended over ``lambda >= 0``.

- A_c: GAE(gamma, lambda) advantage of the safety cost b with a safety value net V_c
  (64-64 tanh, like V; fitted with the same (clipped) value loss and weight ``vf_coef``).
  Same gamma and GAE lambda as the reward (the code stores a ``safety_gamma`` 0.5 that it
  never uses, notes §1.7(a)). A_c is not normalised (the thesis writes plain r A_c).
- The safety term is the plain ``r A_c`` of eq. (4-16); the code takes the pessimistic
  max of the unclipped and clipped ratio terms (notes §1.7(a)): ``clip_safety_surrogate``.
- D(tau) is estimated by the batch mean of the safety lambda-returns (the discounted
  safety cost-to-go; the thesis defines D as the discounted safety cost of a trajectory
  and gives no estimator). ``d_bar = safety_threshold = 0`` (thesis §3-1 / code d_0 = 0).
- Multiplier: projected ascent ``lambda <- max(0, lambda + lagrange_lr * L_lambda)``
  once per iteration after the SGD epochs, with ``L_lambda = mean(r A_c) + D - d_bar`` at
  the updated policy (thesis §4-3 refers to the updates of Algorithm 4). The code learns
  log lambda by Adam (notes §1.7(a)): not implemented. ``lagrange_init = 1`` (code
  lambda_0); ``lagrange_lr = 0.05`` chosen as for LPPO (neither source gives it).
- Pixel envs (``pong-safe``): PPO's pong settings; V_c is one dense layer on the shared
  Nature CNN trunk, like V (``onpolicy_common.head_init``). The thesis runs only PPO and
  LPPO on Pong-Safe (§5-4); SPPO there is our extension.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax.agents import onpolicy_common as common
from lyajax.agents import ppo
from lyajax.hparams import hparams_type, traced
from lyajax.losses import ppo as ppo_loss
from lyajax.losses.gae import gae_batch
from lyajax.types import Agent
from lyajax.validation import check_range

FAMILY = "on_policy"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(ppo.Config):
    """SPPO settings: PPO's plus the Lagrangian ones."""

    lagrange_init: float = 1.0  # initial lambda >= 0 (code lambda_0)
    lagrange_lr: float = traced(0.05)  # step of the projected ascent on lambda (module docstring)
    safety_threshold: float = traced(0.0)  # d_bar of eq. (4-16) (thesis §3-1, code d_0)
    clip_safety_surrogate: bool = False  # code: max(r A_c, clip(r) A_c); thesis: r A_c

    def _validate(self, owner: str) -> None:
        super()._validate(owner)
        check_range(owner, "lagrange_init", self.lagrange_init, 0.0)
        check_range(owner, "lagrange_lr", self.lagrange_lr, 0.0)
        check_range(owner, "safety_threshold", self.safety_threshold, 0.0)


Hparams = hparams_type(Config)


def default_config(env_name: str) -> Config:
    """SPPO defaults for ``env_name`` (the PPO settings of Table 5-1)."""
    return Config(**ppo.table_5_1(env_name))


def safety_surrogate(r, safety_adv, clip_eps, clip: bool):
    """Batch mean of ``r A_c`` (eq. 4-16), or the code's pessimistic clipped max."""
    adv = jax.lax.stop_gradient(safety_adv)
    term = r * adv
    if clip:
        term = jnp.maximum(term, jnp.clip(r, 1.0 - clip_eps, 1.0 + clip_eps) * adv)
    return jnp.mean(term)


def make(obs_size: int, action_size: int, config: Config | None = None) -> Agent:
    """SPPO agent; see the module docstring for every choice."""
    cfg = config or Config()
    vc = lambda params, obs, f=None: common.head_apply(params, "safety_value", obs, cfg, f)

    def prepare(state, rollout, batch):
        tr, hp = rollout.transitions, state.hparams
        v_c, v_c_next = vc(state.params, batch["obs"]), vc(state.params, batch["next_obs"])
        adv_c, ret_c = gae_batch(
            tr.safety_cost, v_c, v_c_next, tr.terminated, tr.truncated, hp.gamma, hp.gae_lambda
        )
        return {"safety_value_old": v_c, "safety_adv": adv_c, "safety_ret": ret_c}

    def loss(params, mb, state, r):
        hp = state.hparams
        v_c = vc(params, mb["obs"], mb.get("features"))
        vc_loss = ppo_loss.value_loss(
            v_c, mb["safety_value_old"], mb["safety_ret"], hp.clip_eps, cfg.clip_value_loss
        )
        surr = safety_surrogate(r, mb["safety_adv"], hp.clip_eps, cfg.clip_safety_surrogate)
        lam = jax.lax.stop_gradient(state.duals["lagrange_multiplier"])
        total = lam * surr + hp.vf_coef * vc_loss
        return total, {"train/safety_value_loss": vc_loss, "train/safety_surrogate": surr}

    def post_update(state, batch, rollout):
        hp = state.hparams
        dist = common.dist_apply(state.params["policy"], batch["obs"], cfg)
        r = jnp.exp(common.dist_log_prob(dist, batch["action"], cfg) - batch["log_prob"])
        surr = safety_surrogate(r, batch["safety_adv"], hp.clip_eps, cfg.clip_safety_surrogate)
        constraint = jnp.mean(batch["safety_ret"]) - hp.safety_threshold
        lam = state.duals["lagrange_multiplier"] + hp.lagrange_lr * (surr + constraint)
        lam = jnp.maximum(0.0, lam)
        metrics = {M.LAGRANGE_MULTIPLIER: lam, "train/safety_constraint": constraint}
        return {"lagrange_multiplier": lam}, metrics

    hooks = ppo.Hooks(
        init_params=lambda key: {"safety_value": common.head_init(key, obs_size, cfg)},
        init_duals=lambda: {"lagrange_multiplier": cfg.lagrange_init},
        prepare=prepare,
        loss=loss,
        post_update=post_update,
    )
    return ppo.make_family(obs_size, action_size, cfg, hooks)
