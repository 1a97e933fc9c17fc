"""LCPO: CPO with the Lyapunov decrease condition as its constraint (thesis §5-6-2; notes §1.8).

The trust-region machinery, networks and critic fits are CPO's (:mod:`lyajax.agents.cpo`);
only the constraint and the safety network's target change. With ``L`` the state-only
Lyapunov network (the ``safety`` net) the constraint of each step is the sampled
decrease condition of thesis eq. (4-12) (its LPPO form, notes §1.8 for LCPO)::

    mean( ratio * L(s') - L(s) + alpha3 * b ) <= 0

linearised at theta_old as ``c + b_vec^T x <= 0`` with ``c = mean(L(s') - L(s) + alpha3 b)``
(the ratio is 1 there) and ``b_vec = grad mean(ratio * L(s'))``. Construction details:

- ``L(s')`` uses the TRUE next observation (the code used the post-reset one, notes §1.6
  "next-observation quirk" - not reproduced) and is 0 after a true terminal (absorbing,
  cost-free state). ``L`` is stop-gradient in the policy step, as in the code.
- The weights ``L(s')`` of the constraint function are centred over the batch: this only
  removes a zero-mean term ``mean(L(s')) * mean(grad log pi)`` from its gradient (a
  baseline, as CPO's centred ``A_c``); ``c`` is unchanged.
- L target (``lyapunov_target``; thesis silent for LCPO, Table 5-1 says "Cost" for LPPO on
  Point-Circle): ``"nstep"`` (default) the finite-horizon sum ``sum_{k<N} b_{t+k}`` with
  ``N = lyapunov_horizon = 5`` and edge padding at episode/rollout ends
  (:func:`lyajax.losses.returns.horizon_sum`) - what the code's config (``finite_horizon
  True``, horizon 5) asks for; ``"value"`` the GAE(gamma, 0.5) safety return - what the code
  actually computes with that config (notes §1.8 "wiring quirk"); ``"cost"`` the immediate
  ``b`` (thesis Table 5-1's LPPO choice for Point-Circle).
- Adaptive alpha3 (``alpha3_rule``), starting at 1e-9 and capped at ``alpha3_max = 0.2``
  (notes §1.8; thesis Table 5-1 footnote gives the same cap): ``"thesis"`` eq. (4-13):
  ``alpha3 <- min(1.5 alpha3, cap)`` if the rollout's trajectories had any safety cost
  (``sum_tau b > 0`` over the whole rollout, unfinished paths included, as LPPO), else
  ``min(1.01 alpha3, cap)``;
  ``"code"``: the 1.5 factor when the current, UNFINISHED path of any env has a positive
  safety cost (notes §1.8). The constraint uses alpha3 before its update (Algorithm 4 order).
- ``train/lagrange_multiplier`` is the CPO dual nu of the decrease constraint.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax.agents import cpo
from lyajax.hparams import hparams_type, owner, static, traced
from lyajax.losses import lyapunov as LY
from lyajax.losses.gae import gae_batch
from lyajax.losses.returns import horizon_sum
from lyajax.types import Agent, Rollout
from lyajax.validation import check_choice, check_positive_int, check_range

FAMILY = "on_policy"
TARGETS = ("nstep", "value", "cost")
ALPHA3_RULES = ("thesis", "code")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(cpo.Config):
    """LCPO settings: CPO's (:class:`lyajax.agents.cpo.Config`) plus the Lyapunov ones.

    ``safety_threshold`` and ``constraint_estimator`` are unused (the decrease condition
    has no threshold).
    """

    safety_threshold: float = static(0.0)  # unused: the decrease condition has no threshold
    lyapunov_target: str = "nstep"  # "nstep", "value" or "cost" (module docstring)
    lyapunov_horizon: int = 5  # N of the "nstep" target (code config)
    alpha3_init: float = 1e-9  # initial alpha3 (code; thesis Table 5-1 footnote)
    alpha3_max: float = traced(0.2)  # cap of the adaptive alpha3 (code; thesis Table 5-1 footnote)
    alpha3_rule: str = "thesis"  # "thesis" (eq. 4-13) or "code" (module docstring)

    def __post_init__(self):
        super().__post_init__()
        o = owner(self)
        check_choice(o, "lyapunov_target", self.lyapunov_target, TARGETS)
        check_positive_int(o, "lyapunov_horizon", self.lyapunov_horizon)
        check_range(o, "alpha3_init", self.alpha3_init, 0.0, 1.0, lo_open=True)
        check_range(o, "alpha3_max", self.alpha3_max, self.alpha3_init, 10.0)
        check_choice(o, "alpha3_rule", self.alpha3_rule, ALPHA3_RULES)


Hparams = hparams_type(Config)


def default_config(env_name: str = "") -> Config:
    """LCPO defaults; env-independent (the thesis gives no per-env LCPO table)."""
    del env_name
    return Config()


def unfinished_path_cost(safety_cost: jax.Array, done: jax.Array) -> jax.Array:
    """``[]`` bool: any ``b > 0`` after the last episode end of some env (``[T, N]`` inputs).

    The code's alpha3 signal (notes §1.8: "the current (unfinished) path").
    """
    ends_later = jnp.cumsum(done[::-1], axis=0)[::-1]  # >0 where an end is at t or later
    return jnp.any((safety_cost > 0) & (ends_later == 0))


def lyapunov_constraint(config: Config):
    """The decrease-condition constraint and L targets (module docstring)."""

    def constraint(state, rollout: Rollout, prep: cpo.Prepared):
        trs, hp, act = rollout.transitions, state.hparams, config.critic_activation
        alpha3 = state.duals["alpha3"]
        l_s = cpo.values(state.params["safety"], prep.obs, act)
        l_next = cpo.values(state.params["safety"], prep.next_obs, act) * (1.0 - trs.terminated)
        c = LY.decrease_condition(l_next, l_s, trs.safety_cost, alpha3)  # ratio 1 at theta_old
        if config.lyapunov_target == "nstep":
            done = jnp.maximum(trs.terminated, trs.truncated)
            targets = jax.vmap(horizon_sum, in_axes=(1, 1, None), out_axes=1)(
                trs.safety_cost, done, config.lyapunov_horizon
            )
        elif config.lyapunov_target == "value":
            _, targets = gae_batch(
                trs.safety_cost,
                l_s,
                l_next,
                trs.terminated,
                trs.truncated,
                hp.gamma,
                hp.safety_gae_lambda,
            )
        else:
            targets = trs.safety_cost
        extra = {
            M.LYAPUNOV_DELTA: c,
            M.ALPHA3: alpha3,
            "train/lyapunov_value": jnp.mean(l_s),
            "train/mean_safety_cost": jnp.mean(trs.safety_cost),
        }
        return l_next - jnp.mean(l_next), c, targets, extra

    return constraint


def make(obs_size: int, action_size: int, config: Config | None = None) -> Agent:
    """Build the LCPO agent (``init(key, hparams=None)``, ``act``, ``update``)."""
    config = config or Config()

    def fresh_duals():
        return {
            "lagrange_multiplier": jnp.zeros((), jnp.float32),
            "alpha3": jnp.float32(config.alpha3_init),
        }

    def next_duals(state, rollout, metrics):
        trs = rollout.transitions
        if config.alpha3_rule == "thesis":
            seen = jnp.sum(trs.safety_cost) > 0
        else:
            seen = unfinished_path_cost(trs.safety_cost, jnp.maximum(trs.terminated, trs.truncated))
        alpha3 = LY.alpha3_thesis(state.duals["alpha3"], seen, state.hparams.alpha3_max)
        metrics[M.LYAPUNOV_LOSS] = metrics.pop("train/safety_value_loss")
        return {"lagrange_multiplier": metrics[M.LAGRANGE_MULTIPLIER], "alpha3": alpha3}, metrics

    constraint = lyapunov_constraint(config)
    return cpo.trust_region_agent(
        obs_size, action_size, config, constraint, fresh_duals, next_duals
    )
