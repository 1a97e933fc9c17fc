"""Pieces shared by the on-policy agents (PPO, LPPO, SPPO; reused by CPO/LCPO).

- Gaussian MLP policy with a state-independent log-std and value / Lyapunov MLPs, with the
  OpenAI-baselines structure the thesis adopts (§5-3-1: two hidden layers of 64 tanh units;
  reference notes §1.6: orthogonal init with gain sqrt(2), policy-mean output gain 0.01,
  value output gain 1, log-std initialised at 0, no tanh squash on the action).
- Running observation normalisation (baselines ``VecNormalize``: ``eps 1e-8``, initial
  count ``1e-4``, clip 10; reference notes §1.6).
- :func:`minibatch_sgd`: E epochs x M shuffled minibatches in ``lax.scan`` (baselines PPO2).
- :class:`OnPolicyState`, the agent-state convention of the on-policy trainer: a NamedTuple
  with an ``hparams`` field (the trainer swaps it in to vmap over hyperparameters).
- :func:`make_act` (the policy's ``act``), shared by the PPO and CPO families.
- The PPO family's network choice (``Config.action_dist`` x ``Config.network``):
  :func:`dist_init` / :func:`dist_apply` / :func:`dist_log_prob` / :func:`dist_entropy`,
  :func:`head_init` / :func:`head_apply` (value-like outputs) and :func:`make_dist_act`.
  ``"gaussian"`` x ``"mlp"`` is exactly the Gaussian MLP above; ``"categorical"`` puts a
  softmax head (logits, gain 0.01) over the env's ``Discrete(n)`` actions on the trunk;
  ``"nature_cnn"`` is the pixel trunk of thesis §5-3-1 (:mod:`lyajax.nets_cnn`: 32 8x8/4,
  64 4x4/2, 64 3x3/1, dense 512, ReLU, input / 255) shared by the policy and every scalar
  head (value, Lyapunov, safety value: one dense layer each on its 512 features, as the
  thesis says for LPPO on Pong-Safe and as baselines' CNN policy shares its value head).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from lyajax import categorical, nets, nets_cnn, optim
from lyajax.distributions import gaussian_entropy, gaussian_log_prob, gaussian_sample

SQRT2 = math.sqrt(2.0)
OBS_CLIP = 10.0  # VecNormalize clipob (reference notes §1.6)
OBS_EPS = 1e-8
ACTION_DISTS = ("gaussian", "categorical")  # Config.action_dist
NETWORKS = ("mlp", "nature_cnn")  # Config.network


class RunningStats(NamedTuple):
    """Running mean / variance of observations (parallel Welford merge).

    Attributes:
        mean: ``[obs]``; var: ``[obs]``; count: ``[]`` (starts at 1e-4 as baselines).
    """

    mean: jax.Array
    var: jax.Array
    count: jax.Array


class OnPolicyState(NamedTuple):
    """State of a PPO-family agent.

    Attributes:
        params: dict of parameter pytrees (``policy``, ``value``, and e.g. ``lyapunov``).
        opt_state: optax state of the single Adam over ``params``.
        obs_stats: :class:`RunningStats` used to normalise observations.
        hparams: the agent's ``Hparams`` (float32 scalars, vmappable).
        duals: dict of ``[]`` float32 scalars outside gradient descent
            (``lagrange_multiplier``, ``alpha3``, ...); empty for PPO.
        num_updates: ``[]`` int32, number of completed ``update`` calls.
    """

    params: dict
    opt_state: Any
    obs_stats: RunningStats
    hparams: Any
    duals: dict
    num_updates: jax.Array


# --- networks -------------------------------------------------------------------------


def policy_init(key, obs_size: int, action_size: int, hidden: Sequence[int], init_log_std=0.0):
    """Gaussian policy params: ``trunk`` (tanh MLP), ``mean`` (dense, gain 0.01), ``log_std``.

    Returns:
        dict with ``trunk`` (list of layers ``[obs, *hidden]``), ``mean`` (layer
        ``[hidden[-1], act]``) and ``log_std`` ``[act]``.
    """
    k_trunk, k_mean = jax.random.split(key)
    trunk = nets.mlp_init(k_trunk, [obs_size, *hidden], init="orthogonal", gain=SQRT2)
    mean = nets.dense_init(k_mean, hidden[-1], action_size, init="orthogonal", gain=0.01)
    log_std = jnp.full((action_size,), init_log_std, jnp.float32)
    return {"trunk": trunk, "mean": mean, "log_std": log_std}


def policy_features(params, obs: jax.Array, activation: str = "tanh") -> jax.Array:
    """Latent of the policy trunk, ``[..., hidden[-1]]`` (all layers use ``activation``)."""
    return nets.mlp_apply(params["trunk"], obs, act=activation, final_act=activation)


def policy_apply(params, obs: jax.Array, activation: str = "tanh"):
    """``(mean [..., act], log_std [..., act])`` of the Gaussian policy at ``obs [..., obs]``."""
    h = policy_features(params, obs, activation)
    mean = h @ params["mean"]["w"] + params["mean"]["b"]
    return mean, jnp.broadcast_to(params["log_std"], mean.shape)


def value_init(key, obs_size: int, hidden: Sequence[int]):
    """Scalar-output MLP ``[obs, *hidden, 1]``, orthogonal gain sqrt(2), output gain 1."""
    return nets.mlp_init(key, [obs_size, *hidden, 1], init="orthogonal", gain=SQRT2, last_gain=1.0)


def value_apply(params, obs: jax.Array, activation: str = "tanh") -> jax.Array:
    """V(s) of ``obs [..., obs]`` -> ``[...]``."""
    return nets.mlp_apply(params, obs, act=activation)[..., 0]


def sample_action(key, mean, log_std, deterministic: bool):
    """Sample (or take the mean) and its log-prob; no squash (baselines DiagGaussian)."""
    action = mean if deterministic else gaussian_sample(key, mean, log_std)
    return action, gaussian_log_prob(action, mean, log_std)


def make_act(normalize: bool, activation: str = "tanh") -> Callable:
    """``act(key, state, obs, deterministic=False) -> (action, extras)`` for ONE obs.

    Observations are normalised with ``state.obs_stats`` when ``normalize`` (static);
    extras are ``log_prob []``, ``mean [act]`` and ``log_std [act]``.
    """

    def act(key, state, obs, deterministic=False):
        x = normalize_obs(state.obs_stats, obs, normalize)
        mean, log_std = policy_apply(state.params["policy"], x, activation)
        action, log_prob = sample_action(key, mean, log_std, deterministic)
        return action, {"log_prob": log_prob, "mean": mean, "log_std": log_std}

    return act


# --- the PPO family's policy / network choice -------------------------------------------
# ``config`` below is a ``ppo.Config`` (fields action_dist, network, hidden, activation,
# init_log_std, normalize_obs). Every "gaussian" x "mlp" path calls the functions above
# with the same operations as before, so continuous runs are unchanged bit for bit.


def _cnn(config) -> bool:
    return config.network == "nature_cnn"


def feature_size(config) -> int:
    """Width of the policy trunk's features (a shared head's input)."""
    return nets_cnn.HIDDEN if _cnn(config) else int(config.hidden[-1])


def dist_init(key, obs_size: int, action_size: int, config) -> dict:
    """Policy params for ``config.action_dist`` x ``config.network``.

    - gaussian, mlp: :func:`policy_init` (``trunk``, ``mean``, ``log_std``);
    - categorical, mlp: ``trunk`` and ``logits`` (dense ``[hidden[-1], n]``, gain 0.01);
    - categorical, nature_cnn: :func:`lyajax.nets_cnn.init` with the ``policy`` head only
      (``trunk`` = convs + dense 512, ``policy`` = logits ``[512, n]``, gain 0.01).
    """
    if _cnn(config):
        return nets_cnn.init(key, action_size, heads=("policy",), in_shape=image_shape(obs_size))
    if config.action_dist == "gaussian":
        return policy_init(key, obs_size, action_size, config.hidden, config.init_log_std)
    k_trunk, k_logits = jax.random.split(key)
    trunk = nets.mlp_init(k_trunk, [obs_size, *config.hidden], init="orthogonal", gain=SQRT2)
    logits = nets.dense_init(k_logits, config.hidden[-1], action_size, "orthogonal", 0.01)
    return {"trunk": trunk, "logits": logits}


def image_shape(obs_size: int, channels: int = 4) -> tuple[int, int, int]:
    """``(side, side, channels)`` of a flat square frame stack (``pong``: 28224 -> 84x84x4)."""
    side = math.isqrt(int(obs_size) // channels)
    if side * side * channels != int(obs_size):
        raise ValueError(
            f"network = 'nature_cnn' needs a flat square stack of {channels} frames "
            f"(obs_size = side^2 x {channels}, e.g. 28224 = 84 x 84 x 4), got obs_size {obs_size}"
        )
    return side, side, channels


def features(params, obs: jax.Array, config) -> jax.Array:
    """Trunk features ``[..., feature_size]`` of ``obs [..., obs]`` (pixels: ``/ 255`` inside)."""
    if _cnn(config):
        return nets_cnn.trunk(params, obs)
    return policy_features(params, obs, config.activation)


def dist_apply(params, obs: jax.Array, config, feats: jax.Array | None = None) -> dict:
    """Distribution parameters at ``obs``: ``{"mean", "log_std"}`` ``[..., act]`` (Gaussian)
    or ``{"logits"}`` ``[..., n]`` (categorical). ``feats``: the trunk's features of ``obs``
    if already computed (categorical only; one trunk pass shared by several heads)."""
    if config.action_dist == "gaussian":
        mean, log_std = policy_apply(params, obs, config.activation)
        return {"mean": mean, "log_std": log_std}
    head = params["policy"] if _cnn(config) else params["logits"]
    h = features(params, obs, config) if feats is None else feats
    return {"logits": h @ head["w"] + head["b"]}


def dist_log_prob(dist: dict, action: jax.Array, config) -> jax.Array:
    """log pi(a) ``[...]`` of ``action`` (``[..., act]`` float or ``[...]`` int32)."""
    if config.action_dist == "gaussian":
        return gaussian_log_prob(action, dist["mean"], dist["log_std"])
    return categorical.log_prob(action, dist["logits"])


def dist_entropy(dist: dict, config) -> jax.Array:
    """Entropy ``[...]`` of the policy distribution."""
    if config.action_dist == "gaussian":
        return gaussian_entropy(dist["log_std"])
    return categorical.entropy(dist["logits"])


def head_init(key, obs_size: int, config) -> Any:
    """A scalar head (value, Lyapunov, safety value): its own tanh MLP ``[obs, *hidden, 1]``
    (:func:`value_init`), or with the Nature CNN one dense ``[512, 1]`` (gain 1) on the
    policy's shared trunk."""
    if _cnn(config):
        return nets.dense_init(key, nets_cnn.HIDDEN, 1, "orthogonal", nets_cnn.HEAD_GAINS["value"])
    return value_init(key, obs_size, config.hidden)


def head_apply(
    params: dict, name: str, obs: jax.Array, config, feats: jax.Array | None = None
) -> jax.Array:
    """The scalar head ``params[name]`` at ``obs [..., obs]`` -> ``[...]`` (:func:`head_init`);
    ``feats``: the shared trunk's features of ``obs`` if already computed (CNN only)."""
    if _cnn(config):
        h = features(params["policy"], obs, config) if feats is None else feats
        return (h @ params[name]["w"] + params[name]["b"])[..., 0]
    return value_apply(params[name], obs, config.activation)


def shared_features(params: dict, obs: jax.Array, config) -> jax.Array | None:
    """The CNN trunk's features of ``obs`` (one pass for the policy and every head), or
    ``None`` for the MLP networks (each has its own trunk)."""
    return features(params["policy"], obs, config) if _cnn(config) else None


def make_dist_act(config) -> Callable:
    """``act`` of the PPO family: :func:`make_act` for the Gaussian policy; for the
    categorical one an int32 ``[]`` action (sampled, or the mode when ``deterministic``)
    with extras ``log_prob []`` and ``logits [n]``."""
    if config.action_dist == "gaussian":
        return make_act(config.normalize_obs, config.activation)

    def act(key, state, obs, deterministic=False):
        x = normalize_obs(state.obs_stats, obs, config.normalize_obs)
        logits = dist_apply(state.params["policy"], x, config)["logits"]
        if deterministic:
            action = categorical.mode(logits)
        else:
            action = categorical.sample(key, logits)
        return action, {"log_prob": categorical.log_prob(action, logits), "logits": logits}

    return act


# --- observation normalisation ---------------------------------------------------------


def stats_init(obs_size: int) -> RunningStats:
    return RunningStats(
        mean=jnp.zeros((obs_size,), jnp.float32),
        var=jnp.ones((obs_size,), jnp.float32),
        count=jnp.asarray(1e-4, jnp.float32),
    )


def stats_update(stats: RunningStats, batch: jax.Array) -> RunningStats:
    """Merge a batch ``[B, obs]`` into the running moments (Chan et al. parallel update)."""
    b_mean = jnp.mean(batch, axis=0)
    b_var = jnp.var(batch, axis=0)
    b_count = jnp.asarray(batch.shape[0], jnp.float32)
    delta = b_mean - stats.mean
    total = stats.count + b_count
    mean = stats.mean + delta * b_count / total
    m2 = stats.var * stats.count + b_var * b_count + delta**2 * stats.count * b_count / total
    return RunningStats(mean=mean, var=m2 / total, count=total)


def normalize_obs(stats: RunningStats, obs: jax.Array, enabled: bool) -> jax.Array:
    """``clip((obs - mean) / sqrt(var + 1e-8), -10, 10)`` when ``enabled`` (static)."""
    if not enabled:
        return obs
    z = (obs - stats.mean) / jnp.sqrt(stats.var + OBS_EPS)
    return jnp.clip(z, -OBS_CLIP, OBS_CLIP)


# --- minibatch SGD --------------------------------------------------------------------


def minibatch_sgd(
    key: jax.Array,
    params: Any,
    opt_state: Any,
    batch: Any,
    loss_fn: Callable[[Any, Any], tuple[jax.Array, dict]],
    tx: optax.GradientTransformation,
    lr: jax.Array,
    num_epochs: int,
    num_minibatches: int,
) -> tuple[Any, Any, dict]:
    """E epochs of M shuffled minibatches of ``batch`` (leading axis ``[B]``), Adam each.

    Args:
        key: PRNG key for the per-epoch permutations.
        batch: pytree of ``[B, ...]`` arrays; ``B`` must be divisible by ``num_minibatches``
            (callers validate before tracing, with a message naming their config field).
        loss_fn: ``loss_fn(params, minibatch) -> (loss, metrics)``.
        lr: ``[]`` learning rate for this update (traced, e.g. linearly decayed).

    Returns:
        ``(params, opt_state, metrics)`` with metrics averaged over all E*M steps, plus
        ``train/grad_norm`` (before clipping).
    """
    n = jax.tree.leaves(batch)[0].shape[0]
    size = n // num_minibatches
    grad_fn = jax.value_and_grad(loss_fn, has_aux=True)

    def minibatch_step(carry, mb):
        p, o = carry
        (_, metrics), grads = grad_fn(p, mb)
        metrics = dict(metrics, **{"train/grad_norm": _global_norm(grads)})
        p, o = optim.apply(tx, o, p, grads, lr)
        return (p, o), metrics

    def epoch(carry, k):
        perm = jax.random.permutation(k, n)
        shuffled = jax.tree.map(
            lambda x: x[perm].reshape((num_minibatches, size) + x.shape[1:]), batch
        )
        return jax.lax.scan(minibatch_step, carry, shuffled)

    (params, opt_state), metrics = jax.lax.scan(
        epoch, (params, opt_state), jax.random.split(key, num_epochs)
    )
    return params, opt_state, jax.tree.map(jnp.mean, metrics)


def _global_norm(tree: Any) -> jax.Array:
    return jnp.sqrt(sum(jnp.sum(jnp.square(x)) for x in jax.tree.leaves(tree)))


def flatten_time_env(tree: Any) -> Any:
    """Merge the leading ``[T, N]`` axes of every leaf into ``[T * N]``."""
    return jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), tree)
