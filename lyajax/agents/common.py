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

Also here: the config bases of the SAC family (:class:`SACFamilyConfig`, with a
multiplier :class:`MultiplierSACConfig`, with twin and safety critics
:class:`SafeSACConfig`), which hold the shared fields and their checks; the checks DDPG
and the Lyapunov agents share (:func:`check_learning`, :func:`check_alpha3`); and the
log-temperature / log-multiplier pieces of the SAC family (:func:`fresh_log_alpha_lagrange`,
:func:`lagrange_step`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax import distributions as D
from lyajax import metrics as M
from lyajax import nets, optim
from lyajax.hparams import Traced, owner, traced
from lyajax.losses import lagrangian as LG
from lyajax.types import Agent
from lyajax.validation import check_choice, check_range, check_widths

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


def fresh_networks(tx, **networks) -> dict:
    """State fields of new networks: for each ``name=params`` the params, the target copy
    ``target_<name>`` (Algorithms 1-3 start the targets equal) and ``opt_<name>``, its
    Adam state."""
    fields = {}
    for name, params in networks.items():
        fields |= {name: params, f"target_{name}": params, f"opt_{name}": tx.init(params)}
    return fields


#: The Adam state field of a differentiated part, where it is not ``opt_<name>``.
OPT_FIELDS = {
    "log_alpha": "opt_alpha",
    "log_lagrange": "opt_lagrange",
    "safety_critic": "opt_safety",
}


def adam_steps(tx, st: Any, grads: Any, lr_scale, **lrs) -> dict:
    """One Adam step per differentiated part: for each ``name=lr`` the part ``st.<name>``
    moves along ``grads.<name>`` with learning rate ``lr * lr_scale``; its Adam state is
    ``st.opt_<name>`` (or :data:`OPT_FIELDS`). Returns the new fields of both."""
    fields = {}
    for name, lr in lrs.items():
        opt_field = OPT_FIELDS.get(name, f"opt_{name}")
        value, opt = optim.apply(
            tx, getattr(st, opt_field), getattr(st, name), getattr(grads, name), lr * lr_scale
        )
        fields |= {name: value, opt_field: opt}
    return fields


def params_type(name: str, fields: str) -> type:
    """The NamedTuple ``name`` of an agent's differentiated parts (``fields``, space
    separated, each a state field of that name); gradients come back in the same type."""
    cls = NamedTuple(name, [(f, Any) for f in fields.split()])
    cls.__doc__ = f"The differentiated part of the agent state: {', '.join(cls._fields)}."
    return cls


def params_of(params_cls: type, st: Any) -> Any:
    """``params_cls`` (an agent's NamedTuple of differentiated parts) filled from the
    same-named fields of the state ``st``."""
    return params_cls(**{name: getattr(st, name) for name in params_cls._fields})


def params_getter(params_cls: type):
    """``params_of(st)``: the ``params_cls`` of a state (what the agent's ``losses``
    differentiates), by :func:`params_of`."""

    def get(st: Any) -> Any:
        return params_of(params_cls, st)

    get.__doc__ = f"The :class:`{params_cls.__name__}` of a state (what ``losses`` differentiates)."
    return get


def state_type(name: str, networks: str, logs: str) -> type:
    """The NamedTuple ``name`` of a SAC-family agent state (fields space separated).

    Fields, in this order: the ``networks``, their ``target_<name>`` copies, the scalar
    ``logs`` (log alpha, log lambda), the Adam state of each network and log
    (``opt_<name>`` or :data:`OPT_FIELDS`), then ``hparams``: the layout of
    :func:`fresh_networks`, :func:`fresh_log_alpha_lagrange` and :func:`adam_steps`.
    """
    nets_, logs_ = networks.split(), logs.split()
    opts = [OPT_FIELDS.get(n, f"opt_{n}") for n in nets_ + logs_]
    fields = [*nets_, *(f"target_{n}" for n in nets_), *logs_, *opts, "hparams"]
    cls = NamedTuple(name, [(f, Any) for f in fields])
    cls.__doc__ = f"State of the agent: {', '.join(cls._fields)}."
    return cls


def polyak_targets(st, tau: jax.Array, **online) -> dict:
    """The ``target_<name>`` fields of ``st`` after one :func:`soft_update` towards each
    ``name=params``."""
    return {
        f"target_{n}": soft_update(getattr(st, f"target_{n}"), p, tau) for n, p in online.items()
    }


def batched(fn, *static):
    """vmap ``fn(params, obs, action, *static)`` over a batch of ``(obs, action)``."""
    return jax.vmap(lambda p, o, a: fn(p, o, a, *static), in_axes=(None, 0, 0))


def default_objective(env_name: str) -> str:
    """``"reward"`` for the thesis's CMDP tasks (names with ``-safe``, and Point-Circle,
    thesis §5-1-2), ``"cost"`` for its MDP tasks: the baselines maximise the reward of a
    CMDP task and minimise the cost of an MDP task (thesis §5-6)."""
    return "reward" if ("-safe" in env_name or env_name.startswith("point-circle")) else "cost"


# --- configs: the SAC-family bases and shared validation --------------------------------

#: Hidden activations of the agents' MLPs (thesis §5-3: tanh; the original code: relu).
ACTIVATIONS = ("tanh", "relu", "elu")


def check_learning(owner: str, cfg: Any, lr_fields: Sequence[str]) -> None:
    """Off-policy learning settings: each of ``lr_fields`` in [0, 1], ``gamma`` in [0, 1)
    (a discounted target), Polyak ``tau`` in (0, 1] (thesis Alg. 1-3)."""
    for f in lr_fields:
        check_range(owner, f, getattr(cfg, f), 0.0, 1.0)
    check_range(owner, "gamma", cfg.gamma, 0.0, 1.0, hi_open=True)
    check_range(owner, "tau", cfg.tau, 0.0, 1.0, lo_open=True)


def check_alpha3(owner: str, alpha3: float, lyapunov: str) -> None:
    """``alpha3 >= 0``; in [0, 1) for a ``"cost"`` Lyapunov function (thesis §5-5)."""
    if lyapunov == "cost":
        check_range(owner, "alpha3", alpha3, 0.0, 1.0, hi_open=True)
    else:
        check_range(owner, "alpha3", alpha3, 0.0, None)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SACFamilyConfig(Traced):
    """Fields and checks of every SAC-family config (SAC, LAC, LSAC, SSAC).

    Each agent's ``Config`` docstring gives its values and their sources.

    Attributes:
        activation: hidden activation of all networks (§5-3-2: tanh; code: relu).
        lr_actor: actor learning rate.
        lr_alpha: temperature learning rate (code: the actor lr).
        gamma: discount, in [0, 1).
        tau: Polyak target smoothing, in (0, 1] (thesis Alg. 1-3).
        target_entropy: H_t of eq. (4-6), finite; ``None`` = -dim(A).
        alpha_init: alpha0 > 0.

    Checks, also of a subclass's fields: every ``lr_*`` in [0, 1] and every ``*hidden`` a
    tuple of widths (:func:`lyajax.validation.check_widths`).
    """

    activation: str = "tanh"
    lr_actor: float = traced(1e-4)
    lr_alpha: float = traced(1e-4)
    gamma: float = traced(0.99)
    tau: float = traced(0.005)
    target_entropy: float | None = traced(None)
    alpha_init: float = traced(1.0)

    def __post_init__(self):
        self._validate(owner(self))

    def _validate(self, o: str) -> None:
        check_choice(o, "activation", self.activation, ACTIVATIONS)
        names = [f.name for f in dataclasses.fields(self)]
        check_learning(o, self, [n for n in names if n.startswith("lr_")])
        for n in names:
            if n.endswith("hidden"):
                check_widths(o, n, getattr(self, n))
        check_range(o, "alpha_init", self.alpha_init, 0.0, None, lo_open=True)
        if self.target_entropy is not None:
            check_range(o, "target_entropy", self.target_entropy)


@dataclasses.dataclass(frozen=True, kw_only=True)
class MultiplierSACConfig(SACFamilyConfig):
    """The SAC family with a multiplier lambda learned in log space and clipped (LAC,
    LSAC, SSAC; thesis §5-6-1, :mod:`lyajax.losses.lagrangian`).

    Attributes:
        lr_lagrange: lambda lr (code: the actor lr).
        decay_lagrange_lr: decay lambda's lr with the others (GLC code) or keep it (HAN).
        lagrange_init: lambda0, inside the clip.
        lagrange_min: lower clip of lambda, >= 0.
        lagrange_max: upper clip of lambda, > ``lagrange_min``.
    """

    lr_lagrange: float = traced(1e-4)
    decay_lagrange_lr: bool = True
    lagrange_init: float = traced(1.0)
    lagrange_min: float = traced(0.0)
    lagrange_max: float = traced(50.0)

    def _validate(self, o: str) -> None:
        super()._validate(o)
        check_range(o, "lagrange_min", self.lagrange_min, 0.0, None)
        check_range(o, "lagrange_max", self.lagrange_max, self.lagrange_min, None, lo_open=True)
        check_range(o, "lagrange_init", self.lagrange_init, self.lagrange_min, self.lagrange_max)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SafeSACConfig(MultiplierSACConfig):
    """LSAC and SSAC: twin reward critics Q_1, Q_2 and a safety critic besides the actor.

    Attributes:
        actor_hidden: actor widths (§5-3-2: 256-256).
        critic_hidden: twin Q widths (§5-3-2: 256-256).
        safety_hidden: widths of the safety critic (L_c or Q_c; 256-256).
        lr_critic: Q lr (Table 5-2: 3e-4).
    """

    actor_hidden: tuple[int, ...] = (256, 256)
    critic_hidden: tuple[int, ...] = (256, 256)
    safety_hidden: tuple[int, ...] = (256, 256)
    lr_critic: float = traced(3e-4)


# --- log temperature and log multiplier (LAC, LSAC, SSAC) ------------------------------


def fresh_log_alpha_lagrange(tx, hp: Any) -> dict:
    """State fields ``log_alpha``, ``log_lagrange`` (float32 log alpha0 and log lambda0;
    lambda0 floored, then projected to the clip ``[lagrange_min, lagrange_max]``,
    :mod:`lyajax.losses.lagrangian`) and their Adam states ``opt_alpha``, ``opt_lagrange``."""
    log_alpha = jnp.log(hp.alpha_init).astype(jnp.float32)
    log_lag = LG.project_log_multiplier(
        jnp.log(jnp.maximum(hp.lagrange_init, LG.LOG_FLOOR_VALUE)),
        hp.lagrange_min,
        hp.lagrange_max,
    ).astype(jnp.float32)
    return {
        "log_alpha": log_alpha,
        "log_lagrange": log_lag,
        "opt_alpha": tx.init(log_alpha),
        "opt_lagrange": tx.init(log_lag),
    }


def lagrange_step(tx, opt_state, log_lagrange, grad, hp: Any, lr_scale, decay: bool):
    """One Adam step on log lambda, then the projection to the clip (no wind-up).

    The lr is ``hp.lr_lagrange``, times ``lr_scale`` only when ``decay`` (GLC code decays
    it, HAN code does not; notes §1.2/§1.4). Returns ``(log_lagrange, opt_state)``.
    """
    lr = hp.lr_lagrange * (lr_scale if decay else 1.0)
    log_lag, opt_state = optim.apply(tx, opt_state, log_lagrange, grad, lr)
    return LG.project_log_multiplier(log_lag, hp.lagrange_min, hp.lagrange_max), opt_state


def lyapunov_actor_metrics(pi_loss, lag_loss, t_loss, delta, lam, alpha, alpha3, logp) -> dict:
    """The metrics of the actor, multiplier and temperature of LAC and LSAC: the three
    losses, the decrease condition Delta, lambda, alpha, alpha3 and the entropy estimate."""
    return {
        M.ACTOR_LOSS: pi_loss,
        M.LAGRANGE_LOSS: lag_loss,
        M.ALPHA_LOSS: t_loss,
        M.LYAPUNOV_DELTA: delta,
        M.LAGRANGE_MULTIPLIER: lam,
        M.ALPHA: alpha,
        M.ALPHA3: alpha3,
        M.ENTROPY: -jnp.mean(logp),
    }


# --- the agent of a SAC-family module ---------------------------------------------------


def sac_family_agent(
    cfg: Any, obs_size: int, action_size: int, init_state, losses, params_of, apply_grads
) -> Agent:
    """The :class:`~lyajax.types.Agent` of a SAC-family module (conventions:
    :mod:`lyajax.train.off_policy`); one Adam ``tx`` moves every part.

    - ``init(key, hparams=None)``: ``init_state(key, obs_size, action_size, cfg, hp, tx)``
      with ``hp`` the given hparams or ``cfg.hparams(action_size)``.
    - ``update(key, st, batch, lr_scale=1.0)``: one gradient of
      ``losses(cfg, params, st, key, batch)`` at ``params_of(st)``, then
      ``apply_grads(cfg, tx, st, grads, lr_scale, batch) -> (state, extra)``; the metrics
      are the losses' aux with ``extra``.
    - ``act``: :func:`make_act` of ``cfg.activation``.
    """
    tx = optim.adam()

    def init(key, hparams=None):
        hp = cfg.hparams(action_size) if hparams is None else hparams
        return init_state(key, obs_size, action_size, cfg, hp, tx)

    def update(key, st, batch, lr_scale=1.0):
        loss_fn = lambda p: losses(cfg, p, st, key, batch)
        grads, aux = jax.grad(loss_fn, has_aux=True)(params_of(st))
        st, extra = apply_grads(cfg, tx, st, grads, lr_scale, batch)
        return st, aux | extra

    return Agent(init=init, act=make_act(cfg.activation), update=update)
