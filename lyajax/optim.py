"""Adam with a learning rate that is a traced value (so it can be vmapped/swept).

optax's ``scale_by_adam`` holds the moments; the learning rate (an ``Hparams`` field,
possibly times a decay factor) is applied at update time.
"""

from __future__ import annotations

from typing import Any

import jax
import optax


def adam(eps: float = 1e-8, max_grad_norm: float | None = None) -> optax.GradientTransformation:
    """Adam moments (TF defaults b1 0.9, b2 0.999), optional global-norm clip first."""
    parts = [optax.clip_by_global_norm(max_grad_norm)] if max_grad_norm else []
    return optax.chain(*parts, optax.scale_by_adam(eps=eps))


def apply(
    tx: optax.GradientTransformation, opt_state: Any, params: Any, grads: Any, lr: jax.Array
) -> tuple[Any, Any]:
    """One descent step ``params - lr * adam(grads)``; returns ``(params, opt_state)``."""
    updates, opt_state = tx.update(grads, opt_state, params)
    params = jax.tree.map(lambda p, u: p - lr * u, params, updates)
    return params, opt_state
