"""LPPO: PPO with the Lyapunov decrease condition as a Lagrangian term (thesis §4-2-1).

Thesis eq. (4-12), minimised over the policy:
``J(pi) = E[-J_clip(s, a) + lambda (r(theta) L(s') - L(s) + alpha3 b(s))]``
with the clipped surrogate J_clip of eq. (4-11) and the importance ratio r(theta). The
gradient reaches the policy through r(theta) only: ``L(s')`` and ``L(s)`` are
stop-gradient'd (reference notes §1.6 does the same). L(s') is evaluated at the TRUE next
observation; the original code's next-obs quirk (the reset obs at episode ends, notes
§1.6) is NOT reproduced.

Choices, thesis (default) vs original code (named option):

- Lyapunov network: its own 64-64 tanh MLP (thesis §5-3-1, ``lyapunov_net="separate"``);
  the code puts a linear head on the policy trunk (notes §1.6, ``"policy_head"``).
- L target: the immediate safety cost b ("Cost", Table 5-1, ``lyapunov_target="cost"``)
  or the GAE(gamma, lambda) return of b with L as its critic (``"value"``, the code's
  ``approximate_value_function=True``). Loss ``0.5 (L(s) - target)^2`` (thesis Alg. 4);
  ``clip_lyapunov_loss=True`` is the code's PPO2-clipped version; weight 0.5 (code
  ``lf_coef``) in the joint Adam loss.
- Multiplier (``lagrange_update``): ``"projected"`` (default, thesis Algorithm 4) is the
  ascent ``lambda <- max(0, lambda + lagrange_lr * L_lambda)`` once per iteration after
  the SGD epochs, with ``L_lambda`` the batch mean of ``r(theta) L(s') - L(s) + alpha3 b``
  at the updated parameters. ``"log_adam"`` is the code's (notes §1.6): log lambda is a
  parameter of the joint Adam (same learning rate, decay and gradient clip), with the
  loss term ``L_lambda sg(lambda) - sg(L_lambda) log lambda``; lambda is unbounded.
  ``lagrange_init = 1`` is the code's lambda_0 (the thesis gives none);
  ``lagrange_lr = 0.05`` is given by neither source: it makes lambda move at about the
  rate of the code's Adam on log lambda (lr 3e-4 x 320 minibatches ~ 0.1 per iteration).
- Ratio clip in the lambda term (``clip_lyapunov_ratio``, default False = eq. 4-12 as
  written, also the code): True replaces ``r L(s')`` in the POLICY loss by the pessimistic
  ``max(r L', clip(r, 1 - eps, 1 + eps) L')`` (our construction, neither source), so a
  large lambda cannot push the policy out of PPO's trust region; the multiplier signal
  ``L_lambda`` stays unclipped. On Point-Circle over 5e6 env steps (4 seeds, CPU,
  2026-12-17; experiments/RESULTS.md) the defaults' trust region broke on one seed
  (approximate KL up to 252), with the clip on no seed (at most 0.30), and with only
  ``lagrange_lr`` 0.2 on all four (20-66).
- alpha3: adaptive from ``alpha3_init = 1e-9`` up to the bound ``alpha3_max`` (Table 5-1:
  0.8 for Point-Circle, 0.2 for Ant/HalfCheetah/Quadrotor; the table's footnote says "upper
  bound 0.2", the per-env entries are used). Rule eq. (4-13) (``alpha3_rule="thesis"``):
  after each update ``alpha3 <- min(1.5 alpha3, bound)`` if the rollout's summed safety
  cost is > 0, else ``min(1.01 alpha3, bound)``. ``"code"`` (notes §1.6): x1.5 when the
  mean episode safety cost (here: of the episodes ended in the rollout; the code uses the
  last 100 episodes) exceeds its running maximum (initially 0), which is then updated, and
  ALWAYS also x1.01. ``alpha3_adaptive=False`` holds alpha3 at the bound.

Pong-Safe (``default_config("pong-safe")``, Table 5-1 Pong-Safe column and thesis §5-3-1):
the Nature CNN policy with a categorical head (PPO's settings for pong), the Lyapunov head
one dense layer on the shared CNN trunk (``lyapunov_net="policy_head"``; thesis: the
Lyapunov and value networks share the policy network's parameters plus one dense layer
each), L target the cost, and alpha3 = 0.005 held fixed (``alpha3_adaptive=False``): the
table marks only the other columns' alpha3 with the adaptive footnote. The code's Atari
run instead starts an adaptive alpha3 at 1e-9 with cap 0.1 (notes §1.6): ``--set
alpha3_adaptive=true --set alpha3_rule=code --set alpha3_max=0.1``.

Measurements of these choices at small budgets (Point-Circle, CPU): experiments/RESULTS.md,
"LPPO at small budgets".
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax import nets
from lyajax.agents import onpolicy_common as common
from lyajax.agents import ppo
from lyajax.hparams import hparams_type, traced
from lyajax.losses import lyapunov as LY
from lyajax.losses import ppo as ppo_loss
from lyajax.losses.gae import gae_batch
from lyajax.types import Agent
from lyajax.validation import check_choice, check_range

FAMILY = "on_policy"
LOG_LAGRANGE = "log_lagrange_multiplier"  # params key of log lambda (lagrange_update="log_adam")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(ppo.Config):
    """LPPO settings: PPO's (Table 5-1, baselines) plus the Lyapunov ones below."""

    lyapunov_target: str = "cost"  # "cost": L target b (Table 5-1); "value": GAE return of b
    lyapunov_net: str = "separate"  # own 64-64 tanh net (thesis §5-3-1) or "policy_head" (code)
    lyapunov_coef: float = traced(0.5)  # weight of the L loss in the joint loss (code lf_coef)
    clip_lyapunov_loss: bool = False  # PPO2-clipped L loss (code) instead of 0.5 MSE (Alg. 4)
    clip_lyapunov_ratio: bool = False  # pessimistic clip of r in the lambda term (neither source)
    lagrange_update: str = "projected"  # Alg. 4 ascent, or "log_adam" (code, notes §1.6)
    lagrange_init: float = 1.0  # initial lambda >= 0 (code lambda_0)
    lagrange_lr: float = traced(0.05)  # step of the projected ascent on lambda (module docstring)
    alpha3_init: float = 1e-9  # starting alpha3 (Table 5-1 footnote)
    alpha3_max: float = traced(0.8)  # designed bound of eq. (4-13) (Table 5-1, Point-Circle)
    alpha3_rule: str = "thesis"  # eq. (4-13) trigger, or "code" (notes §1.6)
    alpha3_adaptive: bool = True  # False: constant alpha3 = alpha3_max

    def _validate(self, owner: str) -> None:
        super()._validate(owner)
        check_choice(owner, "lyapunov_target", self.lyapunov_target, ("cost", "value"))
        check_choice(owner, "lyapunov_net", self.lyapunov_net, ("separate", "policy_head"))
        check_choice(owner, "alpha3_rule", self.alpha3_rule, ("thesis", "code"))
        check_choice(owner, "lagrange_update", self.lagrange_update, ("projected", "log_adam"))
        if self.lagrange_update == "log_adam":  # log lambda must exist
            check_range(owner, "lagrange_init", self.lagrange_init, 0.0, lo_open=True)
        check_range(owner, "lyapunov_coef", self.lyapunov_coef, 0.0)
        check_range(owner, "lagrange_init", self.lagrange_init, 0.0)
        check_range(owner, "lagrange_lr", self.lagrange_lr, 0.0)
        check_range(owner, "alpha3_init", self.alpha3_init, 0.0, 1e3, lo_open=True)
        check_range(owner, "alpha3_max", self.alpha3_max, self.alpha3_init, 1e3)
        if self.network == "nature_cnn" and self.lyapunov_net == "separate":
            raise ValueError(
                f"{owner}.lyapunov_net = 'separate' is a tanh MLP; with network = "
                "'nature_cnn' the Lyapunov head shares the CNN trunk (thesis §5-3-1); "
                "allowed: lyapunov_net = 'policy_head'"
            )


Hparams = hparams_type(Config)


# Table 5-1: the alpha3 bound per env (Point-Circle 0.8, the MuJoCo tasks 0.2).
_ALPHA3_MAX = {"point-circle": 0.8, "ant": 0.2, "halfcheetah": 0.2, "half-cheetah": 0.2}
_ALPHA3_MAX["quadrotor"] = 0.2


# Table 5-1 Pong-Safe: alpha3 0.005 without the adaptive footnote; the Lyapunov head on the
# shared CNN trunk (thesis §5-3-1). "pong" also matches "pong-safe".
_PIXEL = {"pong": dict(alpha3_max=0.005, alpha3_adaptive=False, lyapunov_net="policy_head")}


def default_config(env_name: str) -> Config:
    """LPPO defaults for ``env_name`` from Table 5-1 (else baselines, bound 0.2)."""
    pixel = next((v for k, v in _PIXEL.items() if env_name.startswith(k)), None)
    if pixel is not None:
        return Config(**pixel, **ppo.table_5_1(env_name))
    bound = next((v for k, v in _ALPHA3_MAX.items() if env_name.startswith(k)), 0.2)
    return Config(alpha3_max=bound, **ppo.table_5_1(env_name))


# --- the ppo.Hooks of LPPO (module-level; ``make`` binds ``cfg``) ----------------------


def lyapunov_values(params: dict, obs: jax.Array, cfg: Config, feats=None) -> jax.Array:
    """L(s) ``[...]`` of ``obs [..., obs]``: the separate net, or a head on the policy trunk
    (``feats``: that trunk's features of ``obs`` if already computed)."""
    if cfg.lyapunov_net == "separate":
        return common.value_apply(params["lyapunov"], obs, cfg.activation)
    h = common.features(params["policy"], obs, cfg) if feats is None else feats
    return (h @ params["lyapunov"]["w"] + params["lyapunov"]["b"])[..., 0]


def init_lyapunov_params(key, *, obs_size: int, cfg: Config) -> dict:
    """``{"lyapunov": ...}`` (and log lambda for ``"log_adam"``), hook ``init_params``."""
    if cfg.lyapunov_net == "separate":
        out = {"lyapunov": common.value_init(key, obs_size, cfg.hidden)}
    else:
        out = {"lyapunov": nets.dense_init(key, common.feature_size(cfg), 1, "orthogonal", 1.0)}
    if cfg.lagrange_update == "log_adam":  # learned by the joint Adam, as the code (notes §1.6)
        out[LOG_LAGRANGE] = jnp.log(jnp.float32(cfg.lagrange_init))
    return out


def init_duals(*, cfg: Config) -> dict:
    """lambda0, alpha3 (its start, or the bound if not adaptive), the code rule's running max."""
    return {
        "lagrange_multiplier": cfg.lagrange_init,
        "alpha3": cfg.alpha3_init if cfg.alpha3_adaptive else cfg.alpha3_max,
        "alpha3_running_max": 0.0,
    }


def lyapunov_targets(state, rollout, batch: dict, *, cfg: Config) -> dict:
    """``[T, N]`` ``lyap_old`` (L(s) before the update) and ``lyap_target`` (b, or the
    GAE return of b with L as its critic), hook ``prepare``."""
    tr, hp = rollout.transitions, state.hparams
    l_s = lyapunov_values(state.params, batch["obs"], cfg)
    if cfg.lyapunov_target == "cost":
        target = tr.safety_cost
    else:
        l_next = lyapunov_values(state.params, batch["next_obs"], cfg)
        _, target = gae_batch(
            tr.safety_cost, l_s, l_next, tr.terminated, tr.truncated, hp.gamma, hp.gae_lambda
        )
    return {"lyap_old": l_s, "lyap_target": target}


def lyapunov_loss(params: dict, mb: dict, state, r: jax.Array, *, cfg: Config):
    """The Lyapunov part of the minibatch loss (eq. 4-12 plus the L fit), hook ``loss``.

    ``lambda Delta_pi + lyapunov_coef L_loss`` with lambda stop-gradient'd (projected
    update) or ``exp(log lambda) Delta_pi - sg(Delta) log lambda`` (``"log_adam"``, code).
    """
    hp, duals = state.hparams, state.duals
    l_s, l_next = (
        lyapunov_values(params, mb["obs"], cfg, mb.get("features")),
        lyapunov_values(params, mb["next_obs"], cfg),
    )
    l_loss = ppo_loss.value_loss(
        l_s, mb["lyap_old"], mb["lyap_target"], hp.clip_eps, cfg.clip_lyapunov_loss
    )
    b, alpha3 = mb["safety_cost"], duals["alpha3"]
    sg = jax.lax.stop_gradient
    delta = LY.decrease_condition(l_next, l_s, b, alpha3, ratio=r)
    delta_pi = delta
    if cfg.clip_lyapunov_ratio:
        delta_pi = LY.decrease_condition(l_next, l_s, b, alpha3, ratio=r, clip_eps=hp.clip_eps)
    if cfg.lagrange_update == "log_adam":  # code: l_lambda sg(lambda) - sg(l_lambda) log lambda
        log_lam = params[LOG_LAGRANGE]
        total = sg(jnp.exp(log_lam)) * delta_pi - sg(delta) * log_lam
    else:
        total = sg(duals["lagrange_multiplier"]) * delta_pi
    total = total + hp.lyapunov_coef * l_loss
    return total, {M.LYAPUNOV_LOSS: l_loss, M.LYAPUNOV_DELTA: delta}


def projected_multiplier(state, batch: dict, cfg: Config) -> jax.Array:
    """``max(0, lambda + lagrange_lr * L_lambda)`` at the updated params (Alg. 4)."""
    p = state.params
    dist = common.dist_apply(p["policy"], batch["obs"], cfg)
    r = jnp.exp(common.dist_log_prob(dist, batch["action"], cfg) - batch["log_prob"])
    l_s, l_next = lyapunov_values(p, batch["obs"], cfg), lyapunov_values(p, batch["next_obs"], cfg)
    delta = LY.decrease_condition(l_next, l_s, batch["safety_cost"], state.duals["alpha3"], ratio=r)
    lam = state.duals["lagrange_multiplier"] + state.hparams.lagrange_lr * delta
    return jnp.maximum(0.0, lam)


def update_duals(state, batch: dict, rollout, *, cfg: Config):
    """lambda (projected step, or exp of the learned log) and alpha3 (eq. 4-13 or the
    code's rule) after SGD, hook ``post_update``. Returns ``(duals, metrics)``."""
    hp, duals = state.hparams, state.duals
    if cfg.lagrange_update == "log_adam":
        lam = jnp.exp(state.params[LOG_LAGRANGE])
    else:
        lam = projected_multiplier(state, batch, cfg)
    alpha3, run_max = duals["alpha3"], duals["alpha3_running_max"]
    if cfg.alpha3_adaptive and cfg.alpha3_rule == "thesis":
        seen = jnp.sum(rollout.transitions.safety_cost) > 0
        alpha3 = LY.alpha3_thesis(alpha3, seen, hp.alpha3_max)
    elif cfg.alpha3_adaptive:
        ep_cost, ended = rollout.episode_safety_cost, rollout.episodes_ended
        alpha3, run_max = LY.alpha3_code(alpha3, run_max, ep_cost, ended, hp.alpha3_max)
    new = {"lagrange_multiplier": lam, "alpha3": alpha3, "alpha3_running_max": run_max}
    metrics = {M.LAGRANGE_MULTIPLIER: lam, M.ALPHA3: alpha3}
    return new, metrics


def make(obs_size: int, action_size: int, config: Config | None = None) -> Agent:
    """LPPO agent: :func:`lyajax.agents.ppo.make_family` with the hooks above."""
    cfg = config or Config()
    hooks = ppo.Hooks(
        init_params=functools.partial(init_lyapunov_params, obs_size=obs_size, cfg=cfg),
        init_duals=functools.partial(init_duals, cfg=cfg),
        prepare=functools.partial(lyapunov_targets, cfg=cfg),
        loss=functools.partial(lyapunov_loss, cfg=cfg),
        post_update=functools.partial(update_duals, cfg=cfg),
    )
    return ppo.make_family(obs_size, action_size, cfg, hooks)
