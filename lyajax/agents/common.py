"""Networks shared by the SAC family (SAC, LAC, LSAC, SSAC): actor, twin Q, Lyapunov critic.

All ``*_apply`` functions take ONE example (``[obs]``, ``[act]``); vmap over the batch.
Parameters are plain pytrees (lists of ``{"w", "b"}`` dicts, :mod:`lyajax.nets`) with
Glorot-uniform kernels and zero biases (TF1 default of the original code, notes §1.0; the
code's Glorot-initialised first-layer bias of the critics is not reproduced).

- Actor: MLP ``hidden`` with ``activation``, one linear layer giving ``[mean, log_std]``;
  ``log_std`` clipped to [-20, 2]; action ``tanh(u)``, ``u ~ N(mean, std)`` with the exact
  tanh log-det correction (notes §1.0 "Actor"); deterministic action ``tanh(mean)``.
- Twin Q: two MLPs on ``concat(s, a)`` with a linear scalar output, stored STACKED (every
  leaf has a leading axis of 2) so that both run as one vmapped matmul.
- Lyapunov critic L_c(s, a) (notes §6 item 1), ``head``:
  ``"sum_of_squares"``: ``L = sum_k f_k(s, a)^2`` where ``f`` is the MLP whose last layer
  (``features`` units, 16 in the LAC paper table, notes §1.2) is a ReLU layer, so L >= 0
  (HAN / SLC code and the LAC paper); ``"linear"``: a linear scalar output (GLC code,
  notes §1.1/§1.4), which can be negative.

Thesis §5-3-2 specifies two hidden layers of 256 tanh units for the actor, Q and Lyapunov
networks; the original code uses ReLU (notes §1.0). ``activation`` selects it per agent.

Also here, for every agent: :func:`float32_hparams` (a config's ``Hparams``), and for the
off-policy configs the validation blocks they share (:func:`check_learning`,
:func:`check_temperature`, :func:`check_alpha3`) and the
log-temperature / log-multiplier pieces of the SAC family (:func:`init_log_alpha_lagrange`,
:func:`lagrange_step`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp

from lyajax import distributions as D
from lyajax import nets, optim
from lyajax.losses import lagrangian as LG
from lyajax.validation import check_range

LYAPUNOV_HEADS = ("sum_of_squares", "linear")


# --- actor --------------------------------------------------------------------------


def actor_init(key: jax.Array, obs_size: int, action_size: int, hidden: Sequence[int]) -> list:
    """Squashed-Gaussian actor: layers ``[obs, *hidden, 2 * act]``."""
    return nets.mlp_init(key, [obs_size, *hidden, 2 * action_size])


def actor_dist(params: list, obs: jax.Array, activation: str) -> tuple[jax.Array, jax.Array]:
    """``(mean [act], log_std [act])`` with ``log_std`` clipped to [-20, 2] (notes §1.0)."""
    out = nets.mlp_apply(params, obs, activation)
    mean, log_std = jnp.split(out, 2, axis=-1)
    return mean, D.clip_log_std(log_std)


def actor_sample(
    key: jax.Array, params: list, obs: jax.Array, activation: str
) -> tuple[jax.Array, jax.Array]:
    """Reparameterised ``(action [act] in (-1, 1), log_prob [])`` (thesis eq. 4-1's f_theta)."""
    mean, log_std = actor_dist(params, obs, activation)
    return D.tanh_gaussian_sample(key, mean, log_std)


#: :func:`actor_sample` over a batch: ``(keys [B], params, obs [B, obs], activation)``.
actor_sample_batch = jax.vmap(actor_sample, in_axes=(0, None, 0, None))


def actor_mode(params: list, obs: jax.Array, activation: str) -> jax.Array:
    """Deterministic action ``tanh(mean)`` (evaluation)."""
    return D.tanh_gaussian_mode(actor_dist(params, obs, activation)[0])


def make_act(activation: str):
    """``act(key, state, obs, deterministic=False)`` for agents whose state has ``.actor``."""

    def act(key, state, obs, deterministic=False):
        if deterministic:
            return actor_mode(state.actor, obs, activation), {}
        action, log_prob = actor_sample(key, state.actor, obs, activation)
        return action, {"log_prob": log_prob}

    return act


# --- critics ------------------------------------------------------------------------


def q_init(
    key: jax.Array, obs_size: int, action_size: int, hidden: Sequence[int], num: int = 2
) -> list:
    """``num`` Q networks ``[obs + act, *hidden, 1]`` stacked on a leading axis."""
    keys = jax.random.split(key, num)
    return jax.vmap(lambda k: nets.mlp_init(k, [obs_size + action_size, *hidden, 1]))(keys)


def q_apply(params: list, obs: jax.Array, action: jax.Array, activation: str) -> jax.Array:
    """``[num]`` Q values of one ``(s, a)`` from stacked params."""
    x = jnp.concatenate([obs, action], axis=-1)
    return jax.vmap(lambda p: nets.mlp_apply(p, x, activation)[0])(params)


def lyapunov_init(
    key: jax.Array,
    obs_size: int,
    action_size: int,
    hidden: Sequence[int],
    head: str,
    features: int = 16,
) -> list:
    """Lyapunov critic params (module docstring): ``[obs + act, *hidden, features or 1]``."""
    if head not in LYAPUNOV_HEADS:
        raise ValueError(f"lyapunov head = {head!r}; allowed: {', '.join(LYAPUNOV_HEADS)}")
    out = features if head == "sum_of_squares" else 1
    return nets.mlp_init(key, [obs_size + action_size, *hidden, out])


def lyapunov_apply(
    params: list, obs: jax.Array, action: jax.Array, activation: str, head: str
) -> jax.Array:
    """``[]`` L_c(s, a) for one example (sum of squared ReLU features, or linear)."""
    x = jnp.concatenate([obs, action], axis=-1)
    if head == "sum_of_squares":
        f = nets.mlp_apply(params, x, activation, final_act="relu")
        return jnp.sum(f * f)
    return nets.mlp_apply(params, x, activation)[0]


# --- helpers ------------------------------------------------------------------------


def soft_update(target, online, tau: jax.Array):
    """Polyak target update ``target <- tau online + (1 - tau) target`` (thesis Alg. 2)."""
    return nets.polyak(target, online, tau)


def batched(fn, *static):
    """vmap ``fn(params, obs, action, *static)`` over a batch of ``(obs, action)``."""
    return jax.vmap(lambda p, o, a: fn(p, o, a, *static), in_axes=(None, 0, 0))


def default_objective(env_name: str) -> str:
    """``"reward"`` for the thesis's CMDP tasks (names with ``-safe``, and Point-Circle,
    thesis §5-1-2), ``"cost"`` for its MDP tasks: the baselines maximise the reward of a
    CMDP task and minimise the cost of an MDP task (thesis §5-6)."""
    return "reward" if ("-safe" in env_name or env_name.startswith("point-circle")) else "cost"


# --- configs: hparams and shared validation ------------------------------------------


def float32_hparams(hparams_cls: type, config: Any, owner: str = "", action_size=None):
    """``hparams_cls`` filled from the same-named fields of ``config``, as float32 scalars.

    A ``target_entropy`` field left at ``None`` becomes ``-action_size`` (H_t = -dim(A),
    the SAC default of Haarnoja et al. that Tables 5-2/5-3 refine per env); ``owner``
    names the config in the error raised when ``action_size`` is then missing.
    """
    vals = []
    for name in hparams_cls._fields:
        value = getattr(config, name)
        if name == "target_entropy" and value is None:
            if action_size is None:
                raise ValueError(f"{owner}.hparams: target_entropy is None; pass action_size")
            value = -float(action_size)
        vals.append(value)
    return hparams_cls(*(jnp.asarray(v, jnp.float32) for v in vals))


def check_learning(owner: str, cfg: Any, lr_fields: Sequence[str]) -> None:
    """Off-policy learning settings: each of ``lr_fields`` in [0, 1], ``gamma`` in [0, 1)
    (a discounted target), Polyak ``tau`` in (0, 1] (thesis Alg. 1-3)."""
    for f in lr_fields:
        check_range(owner, f, getattr(cfg, f), 0.0, 1.0)
    check_range(owner, "gamma", cfg.gamma, 0.0, 1.0, hi_open=True)
    check_range(owner, "tau", cfg.tau, 0.0, 1.0, lo_open=True)


def check_temperature(owner: str, cfg: Any, *, multiplier: bool) -> None:
    """``alpha_init > 0``, a finite ``target_entropy`` or ``None`` (eq. 4-6) and, with
    ``multiplier``, the log-multiplier clip ``0 <= lagrange_min < lagrange_max`` with
    ``lagrange_init`` inside it (thesis §5-6-1, :mod:`lyajax.losses.lagrangian`)."""
    check_range(owner, "alpha_init", cfg.alpha_init, 0.0, None, lo_open=True)
    if multiplier:
        check_range(owner, "lagrange_min", cfg.lagrange_min, 0.0, None)
        check_range(owner, "lagrange_max", cfg.lagrange_max, cfg.lagrange_min, None, lo_open=True)
        check_range(owner, "lagrange_init", cfg.lagrange_init, cfg.lagrange_min, cfg.lagrange_max)
    if cfg.target_entropy is not None:
        check_range(owner, "target_entropy", cfg.target_entropy)


def check_alpha3(owner: str, alpha3: float, lyapunov: str) -> None:
    """``alpha3 >= 0``; in [0, 1) for a ``"cost"`` Lyapunov function (thesis §5-5)."""
    if lyapunov == "cost":
        check_range(owner, "alpha3", alpha3, 0.0, 1.0, hi_open=True)
    else:
        check_range(owner, "alpha3", alpha3, 0.0, None)


# --- log temperature and log multiplier (LAC, LSAC, SSAC) ------------------------------


def init_log_alpha_lagrange(hp: Any) -> tuple[jax.Array, jax.Array]:
    """``(log alpha0, log lambda0)`` float32; lambda0 floored, then projected to the clip
    ``[lagrange_min, lagrange_max]`` (:mod:`lyajax.losses.lagrangian`)."""
    log_alpha = jnp.log(hp.alpha_init).astype(jnp.float32)
    log_lag = LG.project_log_multiplier(
        jnp.log(jnp.maximum(hp.lagrange_init, LG.LOG_FLOOR_VALUE)),
        hp.lagrange_min,
        hp.lagrange_max,
    ).astype(jnp.float32)
    return log_alpha, log_lag


def lagrange_step(tx, opt_state, log_lagrange, grad, hp: Any, lr_scale, decay: bool):
    """One Adam step on log lambda, then the projection to the clip (no wind-up).

    The lr is ``hp.lr_lagrange``, times ``lr_scale`` only when ``decay`` (GLC code decays
    it, HAN code does not; notes §1.2/§1.4). Returns ``(log_lagrange, opt_state)``.
    """
    lr = hp.lr_lagrange * (lr_scale if decay else 1.0)
    log_lag, opt_state = optim.apply(tx, opt_state, log_lagrange, grad, lr)
    return LG.project_log_multiplier(log_lag, hp.lagrange_min, hp.lagrange_max), opt_state
