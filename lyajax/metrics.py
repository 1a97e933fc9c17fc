"""Stable metric names (DESIGN.md §4) and on-device reductions.

Every trainer returns a flat dict of fixed-shape scalars per evaluation; these names are
what the CLI writes to ``metrics.csv`` and what plots and tests refer to.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

# --- evaluation (lyajax.rollout.evaluate, deterministic policy, separate envs) ------
EVAL_RETURN = "eval/return"
EVAL_COST = "eval/cost"
EVAL_SAFETY_COST = "eval/safety_cost"
EVAL_VIOLATION_RATE = "eval/violation_rate"
EVAL_LENGTH = "eval/length"
EVAL_NAMES = (EVAL_RETURN, EVAL_COST, EVAL_SAFETY_COST, EVAL_VIOLATION_RATE, EVAL_LENGTH)
# evaluation episodes that ended in a diverged physics step (envs with info["diverged"] only)
EVAL_DIVERGED = "eval/diverged"

# --- training (means over the gradient steps of one evaluation chunk) --------------
LYAPUNOV_LOSS = "train/lyapunov_loss"
LAGRANGE_MULTIPLIER = "train/lagrange_multiplier"
LAGRANGE_LOSS = "train/lagrange_loss"
LYAPUNOV_DELTA = "train/lyapunov_delta"
ALPHA = "train/alpha"
ALPHA_LOSS = "train/alpha_loss"
ALPHA3 = "train/alpha3"
CRITIC_LOSS = "train/critic_loss"
ACTOR_LOSS = "train/actor_loss"
ENTROPY = "train/entropy"
LEARNING_RATE_SCALE = "train/lr_scale"

# --- trainer bookkeeping ------------------------------------------------------------
ENV_STEPS = "env_steps"
EDGE_BUFFER_SIZE = "train/edge_buffer_size"
BUFFER_SIZE = "train/buffer_size"
STEP_COST = "train/step_cost"
STEP_SAFETY_COST = "train/step_safety_cost"
STEP_REWARD = "train/step_reward"
# training env steps (summed over a seed's envs) in the chunk whose physics diverged and was
# discarded (info["diverged"]); present only for envs that report it (the MJX tasks)
DIVERGED = "train/diverged"


def masked_mean(stacked: dict[str, jax.Array], mask: jax.Array) -> dict[str, jax.Array]:
    """Mean over the leading axis of each ``[n]`` metric, counting only ``mask`` entries.

    Args:
        stacked: dict of ``[n]`` arrays (e.g. one value per iteration of a chunk).
        mask: ``[n]`` bool/float weights; if all zero the result is 0 (not NaN).

    Returns:
        dict of ``[]`` float32 scalars.
    """
    w = mask.astype(jnp.float32)
    denom = jnp.maximum(w.sum(), 1.0)
    return {k: (jnp.asarray(v, jnp.float32) * w).sum() / denom for k, v in stacked.items()}


def mean(stacked: dict[str, jax.Array]) -> dict[str, jax.Array]:
    """Plain mean over the leading axis of every metric."""
    return {k: jnp.asarray(v, jnp.float32).mean(axis=0) for k, v in stacked.items()}
