"""PPO (clipped surrogate, thesis eq. 4-11) with OpenAI-baselines PPO2 defaults.

The thesis uses baselines' PPO2 as its PPO and as the base of LPPO (§4-2-1, §5-3-1,
Table 5-1); reference notes §1.6 lists what PPO2 does. Defaults and sources:

- nets: 64-64 tanh policy and separate 64-64 tanh value, state-independent log-std,
  orthogonal init (``onpolicy_common``) - thesis §5-3-1 / notes §1.6;
- 10 epochs x 32 minibatches, clip 0.2, gamma 0.99, GAE lambda 0.95, lr 3e-4, entropy 0 -
  Table 5-1 (Point-Circle column); linear lr decay ``lr (1 - progress)``, Adam eps 1e-5,
  global-norm clip 0.5, per-minibatch advantage normalisation, clipped value loss with
  coefficient 0.5, running observation normalisation - baselines PPO2 (notes §1.6)
  (the linear decay itself is the trainer's ``lr_scale``, ``OnPolicyConfig.lr_decay``);
- the value target bootstraps through time-limit truncations from the true next
  observation (baselines treats them as terminals: a known bug, not reproduced).

Pixel, discrete-action envs (``pong``, ``pong-safe``; ``action_dist="categorical"``,
``network="nature_cnn"``, see ``onpolicy_common``), defaults and sources:

- Table 5-1, Pong-Safe column: 4 minibatches (the table's "minibatch size 4" is the
  baselines ``nminibatches`` = 4 of the code, notes §1.6), GAE lambda 0.95, entropy
  coefficient 0.01, lr 2.5e-4 (linearly decayed), gamma 0.99;
- original code / baselines Atari PPO2 (notes §1.6): 4 epochs, clip 0.1, no observation
  normalisation (pixels are divided by 255 in the network instead), value-loss weight 0.5,
  gradient clip 0.5; its loop (8 envs x 128 steps, 2e7 steps) is an ``OnPolicyConfig``;
- thesis §5-3-1: the Nature CNN trunk (32 8x8/4, 64 4x4/2, 64 3x3/1, 512, ReLU) shared by
  the policy logits and the value head (one dense layer each).

:func:`config_for_env` sets the two network fields from an env's spaces (a ``Discrete``
action space: categorical; an ``obs_shape`` of rank 3: the Nature CNN).

Not done: baselines' reward normalisation (``VecNormalize`` return scaling) - rewards are
used as the env gives them.

:func:`make_family` is the PPO-family builder that LPPO and SPPO extend through
:class:`Hooks` (extra networks, batch fields, loss terms, multiplier updates).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax import nets, optim
from lyajax.agents import onpolicy_common as common
from lyajax.hparams import Traced, hparams_type, owner, traced
from lyajax.losses import ppo as ppo_loss
from lyajax.losses.gae import gae_batch
from lyajax.types import Agent
from lyajax.validation import check_choice, check_positive_int, check_range, check_widths

FAMILY = "on_policy"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Config(Traced):
    """PPO settings; defaults = Table 5-1 (Point-Circle) and baselines PPO2 (notes §1.6)."""

    hidden: tuple = (64, 64)  # hidden widths of policy and value nets (thesis §5-3-1)
    activation: str = "tanh"  # hidden activation (thesis §5-3-1)
    num_epochs: int = 10  # SGD epochs per rollout (baselines noptepochs)
    num_minibatches: int = 32  # minibatches per epoch; must divide T*N (Table 5-1)
    learning_rate: float = traced(3e-4)  # Adam step size (Table 5-1)
    clip_eps: float = traced(0.2)  # clip range delta of eq. (4-11), in (0, 1) (baselines)
    gamma: float = traced(0.99)  # discount (Table 5-1)
    gae_lambda: float = traced(0.95)  # GAE parameter (Table 5-1)
    ent_coef: float = traced(0.0)  # entropy bonus (Table 5-1)
    vf_coef: float = traced(0.5)  # value-loss weight in the joint loss (baselines)
    max_grad_norm: float = 0.5  # global-norm gradient clip; 0 = off (baselines)
    adam_eps: float = 1e-5  # Adam epsilon (baselines)
    clip_value_loss: bool = True  # PPO2 clipped value loss (False: thesis Alg. 4 plain MSE)
    normalize_advantages: bool = True  # per-minibatch advantage normalisation (baselines)
    normalize_obs: bool = True  # running observation normalisation (baselines VecNormalize)
    init_log_std: float = 0.0  # initial state-independent log-std (baselines)
    action_dist: str = "gaussian"  # "gaussian" (Box actions) or "categorical" (Discrete(n))
    network: str = "mlp"  # "mlp" (hidden, activation) or "nature_cnn" (pixels, thesis §5-3-1)

    def __post_init__(self):
        self._validate(owner(self))

    def _validate(self, owner: str) -> None:
        check_widths(owner, "hidden", self.hidden)
        check_choice(owner, "activation", self.activation, tuple(nets.ACTIVATIONS))
        check_positive_int(owner, "num_epochs", self.num_epochs)
        check_positive_int(owner, "num_minibatches", self.num_minibatches)
        check_range(owner, "learning_rate", self.learning_rate, 0.0, 1.0, lo_open=True)
        check_range(owner, "clip_eps", self.clip_eps, 0.0, 1.0, lo_open=True, hi_open=True)
        check_range(owner, "gamma", self.gamma, 0.0, 1.0)
        check_range(owner, "gae_lambda", self.gae_lambda, 0.0, 1.0)
        check_range(owner, "ent_coef", self.ent_coef, 0.0)
        check_range(owner, "vf_coef", self.vf_coef, 0.0)
        check_range(owner, "max_grad_norm", self.max_grad_norm, 0.0)
        check_range(owner, "adam_eps", self.adam_eps, 0.0, lo_open=True)
        check_range(owner, "init_log_std", self.init_log_std, -20.0, 2.0)
        check_choice(owner, "action_dist", self.action_dist, common.ACTION_DISTS)
        check_choice(owner, "network", self.network, common.NETWORKS)
        if self.network == "nature_cnn" and self.action_dist != "categorical":
            raise ValueError(
                f"{owner}.network = 'nature_cnn' needs action_dist = 'categorical' (the "
                f"pixel envs have discrete actions), got action_dist = {self.action_dist!r}"
            )
        if self.network == "nature_cnn" and self.normalize_obs:
            raise ValueError(
                f"{owner}.normalize_obs = True with network = 'nature_cnn': pixels are "
                "scaled by 1/255 inside the network; allowed: normalize_obs = False"
            )


Hparams = hparams_type(Config)


# Table 5-1 per env (minibatch count, learning rate, entropy); other envs: baselines.
_TABLE_5_1 = {
    "point-circle": dict(num_minibatches=32, learning_rate=3e-4),
    "ant": dict(num_minibatches=32, learning_rate=3e-4),
    "halfcheetah": dict(num_minibatches=32, learning_rate=3e-4),
    "half-cheetah": dict(num_minibatches=32, learning_rate=3e-4),
    "quadrotor": dict(num_minibatches=16, learning_rate=1e-3),
    # Pong-Safe column (4 minibatches, ent 0.01, lr 2.5e-4) plus what the code's baselines
    # Atari PPO2 fixes (notes §1.6: 4 epochs, clip 0.1, no VecNormalize) and the network
    # of thesis §5-3-1; "pong" also matches "pong-safe"
    "pong": dict(
        num_minibatches=4,
        learning_rate=2.5e-4,
        ent_coef=0.01,
        num_epochs=4,
        clip_eps=0.1,
        normalize_obs=False,
        action_dist="categorical",
        network="nature_cnn",
    ),
}


def table_5_1(env_name: str) -> dict:
    """Table 5-1 overrides for ``env_name`` (matched by prefix; ``{}`` if not listed)."""
    for prefix, values in _TABLE_5_1.items():
        if env_name.startswith(prefix):
            return dict(values)
    return {}


def default_config(env_name: str) -> Config:
    """PPO defaults for ``env_name`` (Table 5-1 where it has a column, else baselines)."""
    return Config(**table_5_1(env_name))


def config_for_env(config: Config, env: Any) -> Config:
    """``config`` with ``action_dist`` / ``network`` set from ``env``'s spaces: a ``Discrete``
    action space (one with an ``n``) -> categorical; an ``obs_shape`` of rank 3 (an image,
    e.g. Pong's ``(84, 84, 4)``) -> the Nature CNN without observation normalisation.
    Other envs: ``config`` unchanged."""
    changes = {}
    if hasattr(getattr(env, "action_space", None), "n"):
        changes["action_dist"] = "categorical"
    if len(getattr(env, "obs_shape", ())) == 3:
        changes |= {"network": "nature_cnn", "normalize_obs": False}
    return dataclasses.replace(config, **changes) if changes else config


class Hooks(NamedTuple):
    """Extension points of :func:`make_family` (all pure; shapes per docstring).

    - ``init_params(key) -> dict`` extra parameter subtrees (e.g. ``{"lyapunov": ...}``).
    - ``init_duals() -> dict`` of ``[]`` float32 scalars (multipliers, alpha3, ...).
    - ``prepare(state, rollout, batch) -> dict`` extra ``[T, N]`` batch fields, given the
      ``[T, N]`` base batch (normalised ``obs``/``next_obs``, ``adv``, ``ret``, ...).
    - ``loss(params, mb, state, r) -> (loss, metrics)`` extra minibatch loss; ``r`` is the
      ``[B]`` ratio with gradient; with the Nature CNN ``mb["features"]`` holds the shared
      trunk's features of ``mb["obs"]`` (with gradient).
    - ``post_update(state, batch, rollout) -> (duals, metrics)`` after SGD, with the
      updated ``state`` and the flat ``[T*N]`` batch.
    """

    init_params: Callable = lambda key: {}
    init_duals: Callable = lambda: {}
    prepare: Callable = lambda state, rollout, batch: {}
    loss: Callable = lambda params, mb, state, r: (jnp.zeros((), jnp.float32), {})
    post_update: Callable = lambda state, batch, rollout: (state.duals, {})


def make(obs_size: int, action_size: int, config: Config | None = None) -> Agent:
    """PPO agent (``Agent(init, act, update)``) for ``[obs_size]`` obs, ``[action_size]`` acts."""
    return make_family(obs_size, action_size, config or Config(), Hooks())


def make_family(obs_size: int, action_size: int, config: Config, hooks: Hooks) -> Agent:
    """The PPO-family agent: baselines PPO2 update plus the extensions in ``hooks``.

    ``act`` returns extras ``log_prob []``, ``mean [act]``, ``log_std [act]`` (categorical:
    ``log_prob []``, ``logits [n]``; :func:`lyajax.agents.onpolicy_common.make_dist_act`);
    ``init`` is :func:`init_state` and
    ``update(key, state, rollout, lr_scale=1.0)`` is :func:`update_step`.
    """
    tx = optim.adam(eps=config.adam_eps, max_grad_norm=config.max_grad_norm or None)

    def init(key, hparams=None):
        return init_state(key, obs_size, action_size, config, hooks, tx, hparams)

    def update(key, state, rollout, lr_scale=1.0):
        return update_step(key, state, rollout, lr_scale, config, hooks, tx)

    act = common.make_dist_act(config)
    return Agent(init=init, act=act, update=update)


def init_state(
    key, obs_size: int, action_size: int, config: Config, hooks: Hooks, tx, hparams=None
) -> common.OnPolicyState:
    """Policy and value params (plus ``hooks.init_params``), one Adam state over all of them,
    a fresh normaliser, ``hooks.init_duals`` as float32; ``hparams`` defaults to the config's."""
    k_pi, k_v, k_x = jax.random.split(key, 3)
    params = {
        "policy": common.dist_init(k_pi, obs_size, action_size, config),
        "value": common.head_init(k_v, obs_size, config),
    }
    params.update(hooks.init_params(k_x))
    return common.OnPolicyState(
        params=params,
        opt_state=tx.init(params),
        obs_stats=common.stats_init(obs_size),
        hparams=config.hparams() if hparams is None else hparams,
        duals={k: jnp.float32(v) for k, v in hooks.init_duals().items()},
        num_updates=jnp.zeros((), jnp.int32),
    )


def prepare_batch(state, rollout: Any, config: Config, hooks: Hooks) -> dict:
    """The flat ``[T*N]`` SGD batch of a rollout, from the pre-update params.

    Normalised ``obs`` and TRUE ``next_obs``, their values, GAE advantages ``adv`` and
    lambda-returns ``ret`` (:func:`lyajax.losses.gae.gae_batch`), the collection-time
    ``log_prob``, safety cost and done flags, plus the fields of ``hooks.prepare``.
    """
    tr, hp = rollout.transitions, state.hparams
    norm = lambda o: common.normalize_obs(state.obs_stats, o, config.normalize_obs)
    obs, next_obs = norm(tr.obs), norm(tr.next_obs)
    v = common.head_apply(state.params, "value", obs, config)
    v_next = common.head_apply(state.params, "value", next_obs, config)
    adv, ret = gae_batch(tr.reward, v, v_next, tr.terminated, tr.truncated, hp.gamma, hp.gae_lambda)
    batch = {
        "obs": obs,
        "next_obs": next_obs,
        "action": tr.action,
        "log_prob": rollout.extras["log_prob"],
        "value": v,
        "adv": adv,
        "ret": ret,
        "safety_cost": tr.safety_cost,
        "terminated": tr.terminated,
        "truncated": tr.truncated,
    }
    batch.update(hooks.prepare(state, rollout, batch))
    return common.flatten_time_env(batch)


def minibatch_loss(params, mb: dict, state, config: Config, hooks: Hooks):
    """Joint loss of one minibatch: ``-J_clip + vf_coef L_V - ent_coef H + hooks.loss``.

    J_clip is eq. (4-11) on (optionally normalised) advantages, L_V the (optionally
    PPO2-clipped) value loss; ``hooks.loss`` gets the ``[B]`` ratio with gradient.
    Returns ``(loss, metrics)``.
    """
    hp = state.hparams
    # Nature CNN: one trunk pass at mb["obs"] for the policy and every head (the hooks get
    # it as mb["features"]); MLP: None, each network has its own trunk
    feats = common.shared_features(params, mb["obs"], config)
    if feats is not None:
        mb = dict(mb, features=feats)
    dist = common.dist_apply(params["policy"], mb["obs"], config, feats)
    log_prob = common.dist_log_prob(dist, mb["action"], config)
    adv = ppo_loss.normalize(mb["adv"]) if config.normalize_advantages else mb["adv"]
    pg, diag = ppo_loss.policy_loss(log_prob, mb["log_prob"], adv, hp.clip_eps)
    v = common.head_apply(params, "value", mb["obs"], config, feats)
    vf = ppo_loss.value_loss(v, mb["value"], mb["ret"], hp.clip_eps, config.clip_value_loss)
    entropy = jnp.mean(common.dist_entropy(dist, config))
    extra, extra_metrics = hooks.loss(params, mb, state, ppo_loss.ratio(log_prob, mb["log_prob"]))
    loss = pg + hp.vf_coef * vf - hp.ent_coef * entropy + extra
    metrics = {
        "train/policy_loss": pg,
        "train/value_loss": vf,
        "train/entropy": entropy,
        "train/loss": loss,
        **diag,
        **extra_metrics,
    }
    return loss, metrics


def update_step(key, state, rollout: Any, lr_scale, config: Config, hooks: Hooks, tx):
    """One PPO-family update: :func:`prepare_batch`, ``num_epochs x num_minibatches`` Adam
    steps on :func:`minibatch_loss` (:func:`lyajax.agents.onpolicy_common.minibatch_sgd`),
    ``hooks.post_update``, then the rollout's observations merged into the normaliser
    (after SGD, so the ratio starts at exactly 1). Returns ``(state, metrics)``.
    """
    batch_size = _check_batch(config, rollout)
    hp = state.hparams
    batch = prepare_batch(state, rollout, config, hooks)
    lr = hp.learning_rate * lr_scale
    params, opt_state, metrics = common.minibatch_sgd(
        key,
        state.params,
        state.opt_state,
        batch,
        lambda p, mb: minibatch_loss(p, mb, state, config, hooks),
        tx,
        lr,
        config.num_epochs,
        config.num_minibatches,
    )
    state = state._replace(params=params, opt_state=opt_state)
    duals, extra_metrics = hooks.post_update(state, batch, rollout)
    obs_stats = state.obs_stats
    if config.normalize_obs:
        obs_stats = common.stats_update(obs_stats, rollout.transitions.obs.reshape(batch_size, -1))
    state = state._replace(duals=duals, obs_stats=obs_stats, num_updates=state.num_updates + 1)
    metrics = dict(metrics, **extra_metrics)
    metrics["train/learning_rate"] = lr
    metrics["train/explained_variance"] = _explained_variance(batch["value"], batch["ret"])
    return state, metrics


def _check_batch(config: Config, rollout: Any) -> int:
    """Trace-time check that the minibatch count divides T*N; returns T*N."""
    t_len, n = rollout.transitions.reward.shape[:2]
    size = t_len * n
    if size % config.num_minibatches:
        raise ValueError(
            f"{owner(config)}.num_minibatches = {config.num_minibatches} does not divide "
            f"the rollout batch T*N = {size} (unroll_length {t_len} x num_envs {n}); "
            "allowed: a divisor of T*N"
        )
    return size


def _explained_variance(pred: jax.Array, target: jax.Array) -> jax.Array:
    var = jnp.var(target)
    return jnp.where(var > 0, 1.0 - jnp.var(target - pred) / jnp.maximum(var, 1e-12), 0.0)
