"""MLP init/apply and target updates."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import nets


def test_mlp_shapes_and_manual_forward():
    params = nets.mlp_init(jax.random.key(0), [3, 5, 2])
    assert [p["w"].shape for p in params] == [(3, 5), (5, 2)]
    x = jnp.array([0.1, -0.2, 0.3])
    h = jnp.maximum(x @ params[0]["w"] + params[0]["b"], 0.0)
    ref = h @ params[1]["w"] + params[1]["b"]
    np.testing.assert_allclose(nets.mlp_apply(params, x, "relu"), ref, rtol=1e-6)


def test_orthogonal_init_gain():
    params = nets.mlp_init(jax.random.key(1), [8, 8], init="orthogonal", gain=2.0)
    w = np.asarray(params[0]["w"])
    np.testing.assert_allclose(w.T @ w, 4.0 * np.eye(8), atol=1e-5)


def test_last_gain_scales_output_layer():
    a = nets.mlp_init(jax.random.key(2), [4, 4, 4], init="orthogonal", gain=1.0, last_gain=0.01)
    assert float(jnp.abs(a[-1]["w"]).max()) < 0.02


def test_polyak():
    t = {"w": jnp.zeros(3)}
    o = {"w": jnp.ones(3)}
    np.testing.assert_allclose(nets.polyak(t, o, 0.25)["w"], 0.25 * np.ones(3))


def test_unknown_activation():
    with pytest.raises(ValueError, match="unknown activation"):
        nets.activation("swishy")


def _lapack_batches(fn, *args) -> list[int]:
    """Batch size of every LAPACK custom call in the lowered ``jit(fn)``."""
    import math
    import re

    text = jax.jit(fn).lower(*args).as_text()
    sizes = []
    for line in text.splitlines():
        if "@lapack_" not in line:
            continue
        k = int(re.search(r'num_batch_dims = "(\d+)"', line).group(1))
        dims = re.search(r"\(tensor<([0-9x]+)x[a-z]", line).group(1).split("x")
        sizes.append(math.prod(int(d) for d in dims[:k]))
    return sizes


def test_orthogonal_under_vmap_is_bit_identical_and_unbatched():
    """nets.orthogonal equals the plain initializer, also under (nested) vmap, and its QRs
    stay unbatched there: batched LAPACK calls deadlock XLA:CPU's intra-op pool on 2 cores
    (docs/pong.md, "stalled")."""
    shapes = [(3, 3, 4, 8), (40, 16), (16, 3)]

    def ours(key):
        ks = jax.random.split(key, len(shapes))
        return [nets.orthogonal(k, s, 1.3) for k, s in zip(ks, shapes)]

    def plain(key):
        ks = jax.random.split(key, len(shapes))
        init = jax.nn.initializers.orthogonal(scale=1.3)
        return [init(k, s, jnp.float32) for k, s in zip(ks, shapes)]

    keys = jax.random.split(jax.random.key(3), 6)
    got = jax.vmap(ours)(keys)
    # the reference seed by seed: running vmap(plain) could itself hang on 2 cores
    want = [np.stack(ws) for ws in zip(*(plain(k) for k in keys))]
    for g, w in zip(got, want):
        np.testing.assert_array_equal(np.asarray(g), np.asarray(w))
    nested = jax.vmap(jax.vmap(ours))(keys.reshape(2, 3))
    for g, w in zip(nested, want):
        np.testing.assert_array_equal(np.asarray(g).reshape(w.shape), np.asarray(w))
    for g, s in zip(ours(keys[0]), shapes):
        assert g.shape == s and g.dtype == jnp.float32
    assert max(_lapack_batches(jax.vmap(plain), keys)) == 6  # what the wrapper avoids
    batches = _lapack_batches(jax.vmap(jax.vmap(ours)), keys.reshape(2, 3))
    assert batches and max(batches) == 1
