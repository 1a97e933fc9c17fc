"""Policy network reduction by group lasso (thesis chapter 7, after DropNeuron).

For a layer's weight matrix ``W [n_in, n_out]`` (``nets.mlp_init`` layout: ``x @ W``), the
column ``W[:, j]`` holds the weights INTO unit j and the row ``W[i, :]`` the weights OUT OF
input i. The regulariser of chapter 7 is

    R = lambda1 sum_l sum_j ||W^l[:, j]||_2 + lambda2 sum_l sum_i ||W^l[i, :]||_2,

summed over the regularised layers (chapter 7: the middle three of the DDPG actor
4-256-256-256-128-1, i.e. every layer but the first and the last: :func:`middle_layers`).

Exact zeros: chapter 7 adds the (sub)gradient of R to the policy gradient, which drives
groups towards zero but practically never onto it. Here R is applied as a PROXIMAL step
after each actor step with the actor's step size eta: block soft-thresholding of every
column, ``W[:, j] <- W[:, j] max(0, 1 - eta lambda1 / ||W[:, j]||)``, then of every row
with ``eta lambda2`` (:func:`prox_group_lasso`). Each part is the exact proximal operator
of its own term; columns and rows overlap, so their composition is the usual cheap
approximation of the proximal operator of the sum, not that operator itself. Groups that
the prox sets to zero are exactly 0.0, so the compression ratio (zero weights / weights,
chapter 7's definition, biases not counted) is measured by counting, not by a threshold.

DDPG, LDDPG and LAC take it as a config option, ``lyajax train --algo ddpg --set
group_lasso=l1,l2`` (likewise ``--algo lddpg`` / ``--algo lac``): their updates call
:func:`actor_group_lasso` on the actor right after its Adam step and before the Polyak
target update; at (0, 0) it adds nothing to the program. :func:`with_group_lasso` wraps any
agent whose state has ``actor`` (a list of layer dicts) and ``hparams.lr_actor``; the
penalties are carried in the state, so one compiled program can ``vmap`` over several
(lambda1, lambda2), including the unregularised (0, 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lyajax.types import Agent

_TINY = 1e-12
#: metric of the share of exact zeros in the regularised layers after an update
COMPRESSION = "train/actor_compression"


def middle_layers(num_layers: int) -> tuple[int, ...]:
    """Indices of every layer but the first and the last (chapter 7's "middle" layers)."""
    return tuple(range(1, num_layers - 1))


def group_norms(w: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(||W[:, j]|| [n_out], ||W[i, :]|| [n_in])``."""
    return jnp.sqrt(jnp.sum(w * w, 0)), jnp.sqrt(jnp.sum(w * w, 1))


def group_lasso(
    params: Sequence[dict], lambda1, lambda2, layers: Sequence[int] | None = None
) -> jax.Array:
    """``[]`` R of chapter 7 over ``layers`` (default: :func:`middle_layers`)."""
    layers = middle_layers(len(params)) if layers is None else layers
    total = jnp.zeros((), jnp.float32)
    for idx in layers:
        cols, rows = group_norms(params[idx]["w"])
        total = total + lambda1 * jnp.sum(cols) + lambda2 * jnp.sum(rows)
    return total


def _shrink(w: jax.Array, threshold: jax.Array, axis: int) -> jax.Array:
    norm = jnp.sqrt(jnp.sum(w * w, axis, keepdims=True))
    scale = jnp.maximum(0.0, 1.0 - threshold / jnp.maximum(norm, _TINY))
    return jnp.where(norm > threshold, w * scale, 0.0)


def prox_matrix(w: jax.Array, t1, t2) -> jax.Array:
    """Column block soft-threshold with ``t1``, then row block soft-threshold with ``t2``."""
    return _shrink(_shrink(w, t1, 0), t2, 1)


def prox_group_lasso(
    params: Sequence[dict], lambda1, lambda2, step, layers: Sequence[int] | None = None
) -> list[dict]:
    """The proximal step of ``step * R`` on ``layers`` (module docstring); biases untouched."""
    layers = middle_layers(len(params)) if layers is None else layers
    out = [dict(p) for p in params]
    for idx in layers:
        out[idx]["w"] = prox_matrix(params[idx]["w"], step * lambda1, step * lambda2)
    return out


def compression(params: Sequence[dict], layers: Sequence[int] | None = None) -> list[jax.Array]:
    """Per layer, zero weights / weights (chapter 7's compression ratio; biases excluded)."""
    layers = range(len(params)) if layers is None else layers
    return [jnp.mean(params[i]["w"] == 0.0) for i in layers]


def zero_share(params: Sequence[dict], layers: Sequence[int] | None = None) -> jax.Array:
    """``[]`` zero weights / weights pooled over ``layers`` (default: the middle layers)."""
    layers = middle_layers(len(params)) if layers is None else layers
    zeros = sum(jnp.sum(params[i]["w"] == 0.0) for i in layers)
    total = sum(params[i]["w"].size for i in layers)
    return jnp.float32(0.0) if total == 0 else zeros / total


def compression_metrics(params: Sequence[dict], layers: Sequence[int]) -> dict[str, jax.Array]:
    """``train/actor_compression`` (pooled :func:`zero_share` over ``layers``) and, per layer
    i of ``layers``, ``train/actor_compression_layer<i>`` (its :func:`compression`)."""
    out = {COMPRESSION: zero_share(params, layers)}
    for i, ratio in zip(layers, compression(params, layers), strict=True):
        out[f"{COMPRESSION}_layer{i}"] = ratio
    return out


def actor_group_lasso(
    actor: Sequence[dict],
    lambdas: Sequence[float],
    step,
    metrics: dict,
    layers: Sequence[int] | None = None,
) -> tuple[Sequence[dict], dict]:
    """The ``Config.group_lasso`` step of DDPG, LDDPG and LAC, after the actor's Adam step.

    Args:
        actor: the actor's layers after its gradient step.
        lambdas: the config's static ``(lambda1, lambda2)``; ``(0, 0)`` returns ``actor``
            and ``metrics`` as they are (nothing enters the compiled program).
        step: the actor's step size of this update (its lr times ``lr_scale``).
        metrics: the update's metrics, extended by :func:`compression_metrics`.
        layers: regularised layers (default: :func:`middle_layers`).

    Returns:
        ``(actor after the proximal step, metrics)``.
    """
    if not any(lambdas):
        return actor, metrics
    idx = middle_layers(len(actor)) if layers is None else tuple(layers)
    actor = prox_group_lasso(actor, lambdas[0], lambdas[1], step, idx)
    return actor, dict(metrics) | compression_metrics(actor, idx)


def check_group_lasso(owner: str, value: Sequence[float]) -> None:
    """A config's ``group_lasso``: two finite numbers >= 0 (``ValueError`` naming it)."""
    ok = len(value) == 2 and all(math.isfinite(v) and v >= 0 for v in value)
    if not ok:
        raise ValueError(
            f"{owner}.group_lasso = {tuple(value)}: expected two finite numbers >= 0 "
            "(lambda1 on columns, lambda2 on rows), e.g. --set group_lasso=1e-3,1e-3"
        )


class GroupLassoState(NamedTuple):
    """An agent state with the penalties of its actor's group lasso.

    Attributes:
        inner: the wrapped agent's state (has ``actor`` and ``hparams.lr_actor``).
        lambdas: ``[2]`` float32 (lambda1 on columns, lambda2 on rows).
    """

    inner: Any
    lambdas: jax.Array

    @property
    def actor(self):
        return self.inner.actor

    @property
    def hparams(self):
        return self.inner.hparams


def with_group_lasso(
    agent: Agent, lambdas: tuple[float, float], layers: Sequence[int] | None = None
) -> Agent:
    """``agent`` with a proximal group-lasso step after every update (module docstring).

    The step size is the actor's learning rate times the update's ``lr_scale``; ``layers``
    defaults to the actor's middle layers. ``update`` metrics gain
    ``train/actor_compression`` (zero share over the regularised layers).
    """
    default = jnp.asarray(lambdas, jnp.float32)

    def init(key, hparams=None):
        inner = agent.init(key) if hparams is None else agent.init(key, hparams)
        return GroupLassoState(inner, default)

    def act(key, st, obs, deterministic=False):
        return agent.act(key, st.inner, obs, deterministic)

    def update(key, st, batch, lr_scale=1.0):
        inner, metrics = agent.update(key, st.inner, batch, lr_scale)
        step = inner.hparams.lr_actor * lr_scale
        idx = middle_layers(len(inner.actor)) if layers is None else tuple(layers)
        actor = prox_group_lasso(inner.actor, st.lambdas[0], st.lambdas[1], step, idx)
        metrics = dict(metrics) | compression_metrics(actor, idx)
        return GroupLassoState(inner._replace(actor=actor), st.lambdas), metrics

    return Agent(init=init, act=act, update=update)
