"""MLPs over plain parameter pytrees (no flax).

Params of an MLP are a list of ``{"w": [in, out], "b": [out]}`` dicts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp

ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "relu": jax.nn.relu,
    "tanh": jnp.tanh,
    "elu": jax.nn.elu,
    "identity": lambda x: x,
}


def activation(name: str) -> Callable[[jax.Array], jax.Array]:
    """Look up an activation by name (raises ``ValueError`` listing known ones)."""
    if name not in ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; known: {sorted(ACTIVATIONS)}")
    return ACTIVATIONS[name]


def orthogonal(key: jax.Array, shape: Sequence[int], scale: float = 1.0) -> jax.Array:
    """``jax.nn.initializers.orthogonal(scale)(key, shape, float32)``, one matrix at a time
    under ``vmap``.

    Under ``vmap`` (over seeds, over sweep points) the initializer's QR would become one
    batched LAPACK call per layer. On XLA:CPU (jaxlib 0.10.2) a batched LAPACK call splits
    its batch over the intra-op thread pool and blocks a pool thread until the parts are done
    (``ParallelBatchMap``); two such calls at once on a 2-thread pool (a 2-core CPU) leave no
    thread to do the parts, and the program never finishes (gdb: both ``tf_XLAEigen`` threads
    in ``lapack_sgeqrf_ffi`` / ``lapack_sorgqr_ffi`` -> ``BlockingCounter::Wait``; docs/pong.md).
    Here the batching rule maps over the batch with ``lax.map`` instead, so every QR has a
    batch of one, which LAPACK runs inline. The values are bit-identical to the batched call
    (same LAPACK routine per matrix; ``tests/lyajax/test_nets.py``).
    """
    init = jax.nn.initializers.orthogonal(scale=scale)
    shape = tuple(int(n) for n in shape)

    @jax.custom_batching.custom_vmap
    def one(k):
        return init(k, shape, jnp.float32)

    @one.def_vmap
    def _one_at_a_time(axis_size, in_batched, k):
        del axis_size
        if not in_batched[0]:
            return one(k), False
        return jax.lax.map(one, k), True

    return one(key)


def dense_init(key: jax.Array, n_in: int, n_out: int, init: str = "glorot", gain: float = 1.0):
    """One dense layer. ``init``: ``glorot`` (uniform, TF default, zero bias),
    ``orthogonal`` (baselines style, scaled by ``gain``, zero bias) or ``lecun``."""
    if init == "glorot":
        w = jax.nn.initializers.glorot_uniform()(key, (n_in, n_out), jnp.float32)
    elif init == "orthogonal":
        w = orthogonal(key, (n_in, n_out), gain)
    elif init == "lecun":
        w = jax.nn.initializers.lecun_normal()(key, (n_in, n_out), jnp.float32)
    else:
        raise ValueError(f"unknown init {init!r}; known: glorot, orthogonal, lecun")
    return {"w": w * (gain if init != "orthogonal" else 1.0), "b": jnp.zeros((n_out,), jnp.float32)}


def mlp_init(
    key: jax.Array,
    sizes: Sequence[int],
    init: str = "glorot",
    gain: float = 1.0,
    last_gain: float | None = None,
) -> list[dict]:
    """Initialise an MLP with layer widths ``sizes = [in, h1, ..., out]``.

    ``last_gain`` overrides the gain of the output layer (e.g. 0.01 for a policy mean).
    """
    keys = jax.random.split(key, len(sizes) - 1)
    layers = []
    for i, (k, n_in, n_out) in enumerate(zip(keys, sizes[:-1], sizes[1:])):
        g = last_gain if (last_gain is not None and i == len(sizes) - 2) else gain
        layers.append(dense_init(k, n_in, n_out, init, g))
    return layers


def mlp_apply(
    params: list[dict], x: jax.Array, act: str = "relu", final_act: str = "identity"
) -> jax.Array:
    """Apply an MLP: hidden layers use ``act``, the last layer ``final_act``."""
    hidden, final = activation(act), activation(final_act)
    for layer in params[:-1]:
        x = hidden(x @ layer["w"] + layer["b"])
    last = params[-1]
    return final(x @ last["w"] + last["b"])


def polyak(target, online, tau):
    """Exponential moving average ``target <- tau * online + (1 - tau) * target``."""
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)
