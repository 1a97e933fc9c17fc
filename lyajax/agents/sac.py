"""SAC: twin soft Q critics, target networks, adaptive temperature (thesis §4-1, §5-6-1).

Two forms (``Config.objective``, :mod:`lyajax.losses.sac`): ``"cost"`` minimises the MDP
cost with the max of the twin Qs (the thesis's MDP baseline, notes §1.3) and the
consistent ``+alpha log pi'`` target sign (the code's sign is not reproduced);
``"reward"`` maximises the reward with the min of the twins (CMDP baseline, notes §1.4).

Update (one gradient step): the twin critics (eq. 4-9, 1/2 MSE), the actor and the
temperature (eq. 4-6 in log space, :func:`lyajax.losses.lagrangian.temperature_loss`) are
all computed from the same pre-update parameters and batch, then applied (the original
code's single ``sess.run``, notes §1.0); then Polyak updates of the target actor and
critics with tau. a' for the target comes from the target (EMA) actor, as in the code
(notes §1.3). Only ``terminated`` stops bootstrapping.

Defaults. Thesis §5-6-1 runs SAC "with the default hyperparameter setting in [27]"
(Haarnoja et al.): lr 3e-4 for actor, critics and temperature, gamma 0.99, tau 0.005,
batch 256, 256-256 ReLU networks, target entropy -dim(A), alpha0 = 1. ``source="code"``
of :func:`default_config` gives the original code's values instead (notes §1.3: lr_a 1e-4,
lr_c 3e-4, gamma 0.995).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax import optim
from lyajax.agents import common as C
from lyajax.losses import lagrangian as LG
from lyajax.losses import sac as S
from lyajax.train import metrics as M
from lyajax.train.config import check_choice, check_range
from lyajax.types import Agent, OffPolicyBatch

FAMILY = "off_policy"


class Hparams(NamedTuple):
    """Sweepable float32 scalars (DESIGN.md §4)."""

    lr_actor: jax.Array
    lr_critic: jax.Array
    lr_alpha: jax.Array
    gamma: jax.Array
    tau: jax.Array
    target_entropy: jax.Array
    alpha_init: jax.Array


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config:
    """SAC settings (defaults: [27] as cited by thesis §5-6-1; see module docstring).

    Attributes:
        objective: ``"cost"`` (MDP, minimise c) or ``"reward"`` (CMDP, maximise r).
        hidden: hidden layer widths of actor and critics ([27]: 256-256).
        activation: hidden activation ([27] and the code: relu).
        lr_actor: actor learning rate ([27]: 3e-4; code: 1e-4).
        lr_critic: critic learning rate (3e-4).
        lr_alpha: temperature learning rate ([27]: 3e-4; code: the actor lr).
        gamma: discount ([27] and Tables 5-2/5-3: 0.99; code: 0.995).
        tau: target smoothing coefficient (0.005).
        target_entropy: H_t; ``None`` means -dim(A) (code default; Table 5-3 CartPole -1).
        alpha_init: initial temperature alpha0 (code: 1.0).
    """

    objective: str = "cost"
    hidden: tuple[int, ...] = (256, 256)
    activation: str = "relu"
    lr_actor: float = 3e-4
    lr_critic: float = 3e-4
    lr_alpha: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    target_entropy: float | None = None
    alpha_init: float = 1.0

    def __post_init__(self):
        check_choice("SACConfig", "objective", self.objective, S.OBJECTIVES)
        check_choice("SACConfig", "activation", self.activation, ("relu", "tanh", "elu"))
        for f in ("lr_actor", "lr_critic", "lr_alpha"):
            check_range("SACConfig", f, getattr(self, f), 0.0, 1.0)
        check_range("SACConfig", "gamma", self.gamma, 0.0, 1.0, hi_open=True)
        check_range("SACConfig", "tau", self.tau, 0.0, 1.0, lo_open=True)
        check_range("SACConfig", "alpha_init", self.alpha_init, 0.0, None, lo_open=True)
        if self.target_entropy is not None:
            check_range("SACConfig", "target_entropy", self.target_entropy)
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise ValueError(f"SACConfig.hidden = {self.hidden!r} must be non-empty widths >= 1")

    def hparams(self, action_size: int | None = None) -> Hparams:
        """The sweepable part as float32 scalars (``target_entropy=None`` -> -action_size)."""
        ent = self.target_entropy
        if ent is None:
            if action_size is None:
                raise ValueError("SACConfig.hparams: target_entropy is None; pass action_size")
            ent = -float(action_size)
        f = lambda x: jnp.asarray(x, jnp.float32)
        return Hparams(
            f(self.lr_actor), f(self.lr_critic), f(self.lr_alpha), f(self.gamma), f(self.tau),
            f(ent), f(self.alpha_init),
        )  # fmt: skip


def default_config(env_name: str, *, source: str = "thesis", objective: str | None = None):
    """Defaults for ``env_name``: [27] via thesis §5-6-1, or the code's (notes §1.3).

    ``objective``: ``"reward"`` on CMDP envs, ``"cost"`` on MDP envs
    (:func:`lyajax.agents.common.default_objective`). Target entropy: -1 for CartPole
    (Table 5-3), else -dim(A).
    """
    check_choice("sac.default_config", "source", source, ("thesis", "code"))
    obj = objective or C.default_objective(env_name)
    ent = -1.0 if "cartpole" in env_name else None
    if source == "code":
        return Config(objective=obj, lr_actor=1e-4, lr_alpha=1e-4, gamma=0.995, target_entropy=ent)
    return Config(objective=obj, target_entropy=ent)


class SACState(NamedTuple):
    actor: Any
    critic: Any
    target_actor: Any
    target_critic: Any
    log_alpha: jax.Array
    opt_actor: Any
    opt_critic: Any
    opt_alpha: Any
    hparams: Hparams


def make(obs_size: int, action_size: int, config: Config) -> Agent:
    """Build the SAC agent (conventions: :mod:`lyajax.train.off_policy`)."""
    cfg, act_fn = config, config.activation
    tx = optim.adam()
    q_batch = C.batched(C.q_apply, act_fn)

    def init(key, hparams: Hparams | None = None) -> SACState:
        hp = cfg.hparams(action_size) if hparams is None else hparams
        k_a, k_q = jax.random.split(key)
        actor = C.actor_init(k_a, obs_size, action_size, cfg.hidden)
        critic = C.q_init(k_q, obs_size, action_size, cfg.hidden)
        log_alpha = jnp.log(hp.alpha_init).astype(jnp.float32)
        return SACState(
            actor, critic, actor, critic, log_alpha,
            tx.init(actor), tx.init(critic), tx.init(log_alpha), hp,
        )  # fmt: skip

    def losses(actor, critic, log_alpha, st: SACState, key, batch):
        hp, tr = st.hparams, batch.main
        k_next, k_pi = jax.random.split(key)
        bsz = tr.obs.shape[0]
        sample = jax.vmap(C.actor_sample, in_axes=(0, None, 0, None))
        a_next, logp_next = sample(
            jax.random.split(k_next, bsz), st.target_actor, tr.next_obs, act_fn
        )
        next_q = q_batch(st.target_critic, tr.next_obs, a_next)
        alpha = jnp.exp(log_alpha)
        signal = tr.cost if cfg.objective == "cost" else tr.reward
        target = S.soft_q_target(
            signal, tr.terminated, next_q, logp_next, jax.lax.stop_gradient(alpha), hp.gamma,
            cfg.objective,
        )  # fmt: skip
        q_loss = S.critic_loss(q_batch(critic, tr.obs, tr.action), target)
        a_pi, logp = sample(jax.random.split(k_pi, bsz), actor, tr.obs, act_fn)
        pi_loss = S.actor_loss(logp, q_batch(jax.lax.stop_gradient(critic), tr.obs, a_pi), alpha,
                               cfg.objective)  # fmt: skip
        t_loss = LG.temperature_loss(log_alpha, logp, hp.target_entropy)
        aux = {M.CRITIC_LOSS: q_loss, M.ACTOR_LOSS: pi_loss, M.ALPHA_LOSS: t_loss,
               M.ALPHA: alpha, M.ENTROPY: -jnp.mean(logp)}  # fmt: skip
        return q_loss + pi_loss + t_loss, aux

    def update(key, st: SACState, batch: OffPolicyBatch, lr_scale=1.0):
        # The three losses touch disjoint parameters (stop-gradients inside), so one grad
        # of their sum gives each its own gradient, all from the same pre-update params.
        grads, aux = jax.grad(losses, argnums=(0, 1, 2), has_aux=True)(
            st.actor, st.critic, st.log_alpha, st, key, batch
        )
        hp = st.hparams
        actor, opt_a = optim.apply(tx, st.opt_actor, st.actor, grads[0], hp.lr_actor * lr_scale)
        critic, opt_q = optim.apply(tx, st.opt_critic, st.critic, grads[1],
                                    hp.lr_critic * lr_scale)  # fmt: skip
        log_alpha, opt_t = optim.apply(tx, st.opt_alpha, st.log_alpha, grads[2],
                                       hp.lr_alpha * lr_scale)  # fmt: skip
        st = st._replace(
            actor=actor, critic=critic, log_alpha=log_alpha,
            target_actor=C.soft_update(st.target_actor, actor, hp.tau),
            target_critic=C.soft_update(st.target_critic, critic, hp.tau),
            opt_actor=opt_a, opt_critic=opt_q, opt_alpha=opt_t,
        )  # fmt: skip
        return st, aux

    return Agent(init=init, act=C.make_act(act_fn), update=update)
