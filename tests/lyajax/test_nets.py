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
