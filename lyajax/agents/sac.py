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

import jax
import jax.numpy as jnp

from lyajax import metrics as M
from lyajax.agents import common as C
from lyajax.hparams import hparams_type, traced
from lyajax.losses import lagrangian as LG
from lyajax.losses import sac as S
from lyajax.types import Agent, OffPolicyBatch
from lyajax.validation import check_choice

FAMILY = "off_policy"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(C.SACFamilyConfig):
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
    lr_critic: float = traced(3e-4)
    lr_alpha: float = 3e-4

    def _validate(self, o: str) -> None:
        super()._validate(o)
        check_choice(o, "objective", self.objective, S.OBJECTIVES)


Hparams = hparams_type(Config)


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


SACState = C.state_type("SACState", "actor critic", "log_alpha")


def init_state(key, obs_size: int, action_size: int, cfg: Config, hp, tx) -> SACState:
    """Fresh SAC state: actor, twin Q, target copies, log alpha0, Adam states."""
    k_a, k_q = jax.random.split(key)
    actor = C.actor_init(k_a, obs_size, action_size, cfg.hidden)
    critic = C.q_init(k_q, obs_size, action_size, cfg.hidden)
    log_alpha = jnp.log(hp.alpha_init).astype(jnp.float32)
    return SACState(
        **C.fresh_networks(tx, actor=actor, critic=critic),
        log_alpha=log_alpha,
        opt_alpha=tx.init(log_alpha),
        hparams=hp,
    )


#: The differentiated parts, in :func:`losses` and in its gradients.
SACParams = C.params_type("SACParams", "actor critic log_alpha")
params_of = C.params_getter(SACParams)


def losses(cfg: Config, params, st: SACState, key, batch: OffPolicyBatch):
    """Sum of the SAC losses and the metrics (module docstring); pure, for tests too.

    ``params`` (:class:`SACParams`) are differentiated, ``st`` gives the targets and
    hparams, and only ``batch.main`` ``[B]`` is used. Returns ``(total, aux)``: the three
    losses touch disjoint parameters (stop-gradients inside), so one gradient of their sum
    gives each its own gradient.
    """
    actor, critic, log_alpha = params.actor, params.critic, params.log_alpha
    hp, tr, act_fn = st.hparams, batch.main, cfg.activation
    q_batch = C.batched(C.q_apply, act_fn)
    k_next, k_pi = jax.random.split(key)
    bsz = tr.obs.shape[0]
    a_next, logp_next = C.actor_sample_batch(
        jax.random.split(k_next, bsz), st.target_actor, tr.next_obs, act_fn
    )
    next_q = q_batch(st.target_critic, tr.next_obs, a_next)
    alpha = jnp.exp(log_alpha)
    signal = tr.cost if cfg.objective == "cost" else tr.reward
    frozen_alpha = jax.lax.stop_gradient(alpha)
    target = S.soft_q_target(
        signal, tr.terminated, next_q, logp_next, frozen_alpha, hp.gamma, cfg.objective
    )
    q_loss = S.critic_loss(q_batch(critic, tr.obs, tr.action), target)
    a_pi, logp = C.actor_sample_batch(jax.random.split(k_pi, bsz), actor, tr.obs, act_fn)
    q_pi = q_batch(jax.lax.stop_gradient(critic), tr.obs, a_pi)
    pi_loss = S.actor_loss(logp, q_pi, alpha, cfg.objective)
    t_loss = LG.temperature_loss(log_alpha, logp, hp.target_entropy)
    aux = {
        M.CRITIC_LOSS: q_loss,
        M.ACTOR_LOSS: pi_loss,
        M.ALPHA_LOSS: t_loss,
        M.ALPHA: alpha,
        M.ENTROPY: -jnp.mean(logp),
    }
    return q_loss + pi_loss + t_loss, aux


def apply_grads(cfg: Config, tx, st: SACState, grads: SACParams, lr_scale, batch=None):
    """One Adam step of actor, critics and log alpha, then Polyak targets (tau).

    Returns ``(state, {})`` (:func:`lyajax.agents.common.sac_family_agent`)."""
    hp = st.hparams
    new = C.adam_steps(
        tx, st, grads, lr_scale, actor=hp.lr_actor, critic=hp.lr_critic, log_alpha=hp.lr_alpha
    )
    targets = C.polyak_targets(st, hp.tau, actor=new["actor"], critic=new["critic"])
    return st._replace(**new, **targets), {}


def make(obs_size: int, action_size: int, config: Config) -> Agent:
    """Build the SAC agent (conventions: :mod:`lyajax.train.off_policy`)."""
    return C.sac_family_agent(
        config, obs_size, action_size, init_state, losses, params_of, apply_grads
    )
