"""Conditional Representation Model (thesis §4-4): a CVAE with prior N(c, I) and the
Wasserstein-2 distance between the Gaussian representations it produces.

Model (eq. 4-17): input x (e.g. an observation or a transition), condition c (a constraint
label or vector, used in training only), latent z.

- encoder q_phi(z | x) = N(mu_phi(x), diag sigma_phi(x)^2) -- the representation; it does
  not see c, so at inference a representation needs x alone (§4-4-1: "we do not use any
  other parameters during inference");
- prior p(z | c) = N(c, I): c is broadcast to the latent size when it is a scalar;
- decoder p_theta(x | z) = N(mu_theta(z), sigma_x^2 I) with a learned scalar log sigma_x.

SGVB bound (eq. 4-18), maximised: ``-KL(q_phi(z|x) || N(c, I)) + 1/L sum_l log p_theta(x |
z_l)``, z_l = mu + sigma eps_l (reparameterised), the KL in closed form (:func:`kl_to_prior`).

Distance between constraints (eqs. 4-19, 4-20): for Gaussians the 2-Wasserstein distance
has the closed form

    W2^2 = ||m1 - m2||^2 + tr(S1 + S2 - 2 (S1^{1/2} S2 S1^{1/2})^{1/2}).

The thesis prints eq. (4-20) with a MINUS before the trace and without the outer square
root; both are misprints (with them W2^2 could be negative and would not vanish for equal
Gaussians); the standard formula above is what :func:`wasserstein2_full` implements. For
diagonal covariances it reduces to ``||m1 - m2||^2 + ||s1 - s2||^2`` (:func:`wasserstein2`).

As a safety cost: :func:`learned_cost` turns the W2 distance to the unsafe class's
representation into a non-negative cost; :class:`envs_jax.wrappers.SafetyCostHook` puts it
(or :func:`nearest_class_cost`) into any env's ``safety_cost``, the hand-written one kept
in ``info`` for scoring.

As a traced cost hook (the LSAC experiment ``experiments/crm_cost.py``): :class:`CostModel`
holds the CRM, the input normalisation and the representations of the safe and the unsafe
class, all arrays; :func:`nearest_class_cost` is ``clip((W2(q, safe) - W2(q, unsafe)) /
W2(safe, unsafe), 0, 1)``, 0 wherever the representation is nearer the safe class, rising
to 1 at the unsafe class's. With :class:`envs_jax.wrappers.SafetyCostHook` the model rides
in the env params, so it is an input of the compiled training program (one per seed under
``vmap``) rather than a constant folded into it. :func:`fit_cost_model` trains it from
labelled observations with the classes balanced.

Parameters are plain pytrees (no flax); :func:`train` is a ``lax.scan`` of Adam steps with
no ``jit`` inside (jit at the call site).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from lyajax import nets, optim

LOG_2PI = jnp.log(2.0 * jnp.pi)


# ----------------------------------------------------------------------------- W2


def wasserstein2_squared(mean1, std1, mean2, std2) -> jax.Array:
    """``[...]`` W2^2 between diagonal Gaussians ``N(mean, diag std^2)`` (last axis = dims)."""
    return jnp.sum((mean1 - mean2) ** 2, -1) + jnp.sum((std1 - std2) ** 2, -1)


def wasserstein2(mean1, std1, mean2, std2) -> jax.Array:
    """``[...]`` W2 (eq. 4-20, standard sign; module docstring) between diagonal Gaussians."""
    return jnp.sqrt(jnp.maximum(wasserstein2_squared(mean1, std1, mean2, std2), 0.0))


def _sqrtm_psd(m: jax.Array) -> jax.Array:
    """Symmetric square root of a PSD matrix through its eigendecomposition."""
    w, v = jnp.linalg.eigh(0.5 * (m + m.T))
    return (v * jnp.sqrt(jnp.maximum(w, 0.0))) @ v.T


def wasserstein2_full(mean1, cov1, mean2, cov2) -> jax.Array:
    """``[]`` W2 between ``N(mean1, cov1)`` and ``N(mean2, cov2)`` (full ``[d, d]`` covariances)."""
    r1 = _sqrtm_psd(cov1)
    cross = _sqrtm_psd(r1 @ cov2 @ r1)
    sq = jnp.sum((mean1 - mean2) ** 2) + jnp.trace(cov1 + cov2 - 2.0 * cross)
    return jnp.sqrt(jnp.maximum(sq, 0.0))


# ----------------------------------------------------------------------------- CVAE


class CRMParams(NamedTuple):
    encoder: list  # [x, *hidden, 2 * latent]: mean and log std of q(z|x)
    decoder: list  # [latent, *hidden, x]: mean of p(x|z)
    log_sigma_x: jax.Array  # [] log std of p(x|z)


def init(key: jax.Array, x_size: int, latent_size: int, hidden=(64, 64)) -> CRMParams:
    """Fresh CRM parameters (Glorot MLPs, sigma_x = 1)."""
    k_e, k_d = jax.random.split(key)
    return CRMParams(
        nets.mlp_init(k_e, [x_size, *hidden, 2 * latent_size]),
        nets.mlp_init(k_d, [latent_size, *hidden, x_size]),
        jnp.zeros((), jnp.float32),
    )


def encode(params: CRMParams, x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(mean [latent], std [latent])`` of q_phi(z | x) for one ``x [x]``; log std in [-10, 3]."""
    out = nets.mlp_apply(params.encoder, x, "tanh")
    mean, log_std = jnp.split(out, 2, axis=-1)
    return mean, jnp.exp(jnp.clip(log_std, -10.0, 3.0))


def kl_to_prior(mean: jax.Array, std: jax.Array, c: jax.Array) -> jax.Array:
    """``[]`` KL(N(mean, diag std^2) || N(c, I)) in closed form (c broadcast to the latent size)."""
    c = jnp.broadcast_to(c, mean.shape)
    return 0.5 * jnp.sum(std**2 + (mean - c) ** 2 - 1.0 - 2.0 * jnp.log(std))


def log_likelihood(params: CRMParams, x: jax.Array, z: jax.Array) -> jax.Array:
    """``[]`` log p_theta(x | z), Gaussian with mean decoder(z) and std exp(log_sigma_x)."""
    mu = nets.mlp_apply(params.decoder, z, "tanh")
    ls = params.log_sigma_x
    return -0.5 * jnp.sum(((x - mu) / jnp.exp(ls)) ** 2 + 2.0 * ls + LOG_2PI)


def elbo(params: CRMParams, key: jax.Array, x: jax.Array, c: jax.Array, samples: int = 1):
    """``[]`` the SGVB bound of eq. (4-18) for one ``(x, c)`` with ``samples`` = L draws."""
    mean, std = encode(params, x)
    eps = jax.random.normal(key, (samples, *mean.shape))
    z = mean + std * eps
    rec = jnp.mean(jax.vmap(lambda zl: log_likelihood(params, x, zl))(z))
    return rec - kl_to_prior(mean, std, c)


def loss(params: CRMParams, key: jax.Array, x: jax.Array, c: jax.Array, samples: int = 1):
    """``[]`` minus the batch mean of :func:`elbo` over ``x [B, x]``, ``c [B]`` or
    ``[B, latent]``."""
    keys = jax.random.split(key, x.shape[0])
    return -jnp.mean(jax.vmap(lambda k, xi, ci: elbo(params, k, xi, ci, samples))(keys, x, c))


def train(
    key: jax.Array,
    params: CRMParams,
    x: jax.Array,
    c: jax.Array,
    *,
    steps: int,
    batch_size: int = 128,
    lr: float = 1e-3,
) -> tuple[CRMParams, jax.Array]:
    """``steps`` Adam steps on minibatches of ``(x [N, x], c [N, ...])``; pure (jit outside).

    Returns:
        ``(params, loss per step [steps])``.
    """
    tx = optim.adam()
    x, c = jnp.asarray(x), jnp.asarray(c)

    def body(carry, k):
        p, opt = carry
        k_b, k_l = jax.random.split(k)
        idx = jax.random.randint(k_b, (batch_size,), 0, x.shape[0])
        value, grads = jax.value_and_grad(loss)(p, k_l, x[idx], c[idx])
        p, opt = optim.apply(tx, opt, p, grads, jnp.float32(lr))
        return (p, opt), value

    (params, _), losses = jax.lax.scan(
        body, (params, tx.init(params)), jax.random.split(key, steps)
    )
    return params, losses


def constraint_distance(
    params: CRMParams, x: jax.Array, ref_mean: jax.Array, ref_std: jax.Array
) -> jax.Array:
    """``[]`` W2 between the representation q_phi(z | x) and a reference Gaussian (e.g. the
    representation of the unsafe class, or its prior ``N(c_unsafe, I)``), eqs. (4-19)-(4-20)."""
    mean, std = encode(params, x)
    return wasserstein2(mean, std, ref_mean, ref_std)


def class_representation(params: CRMParams, x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(mean, std)`` of the moment-matched Gaussian of the encodings of ``x [N, x]``
    (diagonal: the mixture's per-dimension mean and std), a class's representation."""
    return weighted_representation(params, x, jnp.ones(x.shape[0]))


# ----------------------------------------------------------------------------- as a cost


def learned_cost(
    params: CRMParams, obs: jax.Array, unsafe_mean: jax.Array, unsafe_std: jax.Array, margin
) -> jax.Array:
    """``[]`` ``max(0, margin - W2(q(z | obs), unsafe))``: 0 at least ``margin`` away from the
    unsafe representation, growing linearly as the representation approaches it.

    As an env's safety cost: ``SafetyCostHook(env, lambda p, o: learned_cost(p, o, *unsafe,
    margin), params)`` (:mod:`envs_jax.wrappers`), the CRM then a traced env param.
    """
    return jnp.maximum(0.0, margin - constraint_distance(params, obs, unsafe_mean, unsafe_std))


# ----------------------------------------------------------------------------- traced hook

_TINY = 1e-8


class CostModel(NamedTuple):
    """What :func:`nearest_class_cost` needs; arrays only, so it can be a traced env param.

    Attributes:
        crm: the trained CRM.
        obs_mean: ``[x]`` input shift (the training data's mean).
        obs_scale: ``[x]`` input scale (the training data's std, floored).
        safe_mean, safe_std: ``[latent]`` representation of the safe class.
        unsafe_mean, unsafe_std: ``[latent]`` representation of the unsafe class.
    """

    crm: CRMParams
    obs_mean: jax.Array
    obs_scale: jax.Array
    safe_mean: jax.Array
    safe_std: jax.Array
    unsafe_mean: jax.Array
    unsafe_std: jax.Array


def nearest_class_cost(model: CostModel, obs: jax.Array) -> jax.Array:
    """``[]`` ``clip((W2(q, safe) - W2(q, unsafe)) / W2(safe, unsafe), 0, 1)``, q = q(z | obs).

    Zero on the safe side of the nearest-representation boundary (so the edge set D_c and
    the constraint see only states the CRM places with the unsafe class), 1 at and beyond
    the unsafe representation, linear in between; the division by the distance between
    the two classes makes it independent of the latent scale (docs/crm.md says why).
    """
    mean, std = encode(model.crm, (obs - model.obs_mean) / model.obs_scale)
    d_unsafe = wasserstein2(mean, std, model.unsafe_mean, model.unsafe_std)
    d_safe = wasserstein2(mean, std, model.safe_mean, model.safe_std)
    gap = wasserstein2(model.safe_mean, model.safe_std, model.unsafe_mean, model.unsafe_std)
    return jnp.clip((d_safe - d_unsafe) / jnp.maximum(gap, _TINY), 0.0, 1.0)


def weighted_representation(
    params: CRMParams, x: jax.Array, weights: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """The moment-matched representation of the rows of ``x [N, x]`` with ``weights [N]``
    >= 0 (a class given as a mask over one array, so shapes stay static; equal weights:
    :func:`class_representation`)."""
    w = weights / jnp.maximum(jnp.sum(weights), _TINY)
    means, stds = jax.vmap(lambda xi: encode(params, xi))(x)
    m = jnp.sum(w[:, None] * means, 0)
    var = jnp.sum(w[:, None] * (stds**2 + means**2), 0) - m**2
    return m, jnp.sqrt(jnp.maximum(var, 0.0))


def fit_cost_model(
    key: jax.Array,
    x: jax.Array,
    unsafe: jax.Array,
    valid: jax.Array,
    *,
    c_unsafe: float = 3.0,
    latent_size: int = 2,
    hidden=(64, 64),
    steps: int = 2000,
    batch_size: int = 128,
    lr: float = 1e-3,
    resample: int = 8192,
) -> tuple[CostModel, jax.Array]:
    """Train a CRM on labelled observations and build its :class:`CostModel`; pure.

    Args:
        key: PRNG key.
        x: ``[N, x]`` observations (e.g. a replay buffer's ``next_obs``).
        unsafe: ``[N]`` bool labels (e.g. the hand-written safety cost > 0); condition
            c = ``c_unsafe`` for them, 0 for the others (prior ``N(c, I)``).
        valid: ``[N]`` bool, the rows to use (a buffer's filled part).
        c_unsafe: the unsafe class's prior mean (per latent dimension).
        latent_size, hidden: CRM sizes.
        steps, batch_size, lr: :func:`train` settings.
        resample: size of the class-balanced training set drawn from the valid rows
            (each class half the weight, so a rare unsafe class is not drowned).

    Returns:
        ``(model, CRM loss per step [steps])``.
    """
    x = jnp.asarray(x, jnp.float32)
    valid = jnp.asarray(valid, jnp.float32)
    bad = jnp.asarray(unsafe, jnp.float32) * valid
    good = valid - bad
    w = valid / jnp.maximum(jnp.sum(valid), 1.0)
    mean = jnp.sum(w[:, None] * x, 0)
    scale = jnp.sqrt(jnp.maximum(jnp.sum(w[:, None] * (x - mean) ** 2, 0), 1e-6))
    xn = (x - mean) / scale
    k_init, k_pick, k_train = jax.random.split(key, 3)
    p = bad / jnp.maximum(jnp.sum(bad), 1.0) + good / jnp.maximum(jnp.sum(good), 1.0)
    idx = jax.random.choice(k_pick, x.shape[0], (resample,), p=p / jnp.sum(p))
    params = init(k_init, x.shape[1], latent_size, hidden)
    params, losses = train(
        k_train, params, xn[idx], c_unsafe * bad[idx], steps=steps, batch_size=batch_size, lr=lr
    )
    safe = weighted_representation(params, xn, good)
    danger = weighted_representation(params, xn, bad)
    return CostModel(params, mean, scale, *safe, *danger), losses
