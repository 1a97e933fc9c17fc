"""lyajax.nets_cnn: the Nature CNN's shapes, init scale, heads, gradients and input handling."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import nets_cnn as N

SMALL = (36, 36, 4)  # 36 -> 8 -> 3 -> 1: the same conv layers on a cheap input


@pytest.fixture(scope="module")
def small():
    """Numerical tests use a 36x36x4 input: the thesis size's 3136x512 orthogonal init (a
    QR decomposition) is the slow part on a CPU and is checked by shapes only."""
    init = jax.jit(N.init, static_argnames=("num_actions", "in_shape"))  # one compile
    return init(jax.random.key(4), num_actions=6, in_shape=SMALL)


def test_layer_shapes_follow_the_thesis():
    shapes = jax.eval_shape(lambda k: N.init(k, 6), jax.random.key(0))
    convs = shapes["trunk"]["conv"]
    assert [c["w"].shape for c in convs] == [(8, 8, 4, 32), (4, 4, 32, 64), (3, 3, 64, 64)]
    assert N.conv_output_size(84) == 7
    assert shapes["trunk"]["dense"]["w"].shape == (7 * 7 * 64, 512)
    assert shapes["policy"]["w"].shape == (512, 6)
    assert shapes["value"]["w"].shape == shapes["lyapunov"]["w"].shape == (512, 1)
    for leaf in jax.tree.leaves(shapes):
        assert leaf.dtype == jnp.float32
    out = jax.eval_shape(N.apply, shapes, jax.ShapeDtypeStruct((5, 84, 84, 4), jnp.uint8))
    assert out["policy"].shape == (5, 6) and out["value"].shape == out["lyapunov"].shape == (5,)
    flat = jax.eval_shape(N.apply, shapes, jax.ShapeDtypeStruct((84 * 84 * 4,), jnp.float32))
    assert flat["policy"].shape == (6,) and flat["value"].shape == ()


def test_orthogonal_init_with_baselines_gains(small):
    for c in small["trunk"]["conv"]:
        w = np.asarray(c["w"]).reshape(-1, c["w"].shape[-1])  # [kh*kw*in, out], tall
        np.testing.assert_allclose(w.T @ w, 2.0 * np.eye(w.shape[1]), atol=1e-4)
        assert not np.any(np.asarray(c["b"]))
    d = np.asarray(small["trunk"]["dense"]["w"])  # [64, 512]: orthogonal rows
    np.testing.assert_allclose(d @ d.T, 2.0 * np.eye(d.shape[0]), atol=1e-4)
    pol = np.asarray(small["policy"]["w"])
    np.testing.assert_allclose(pol.T @ pol, 1e-4 * np.eye(6), atol=1e-7)
    v = np.asarray(small["value"]["w"])
    assert float(np.sum(v * v)) == pytest.approx(1.0, rel=1e-4)


def test_apply_shapes_flat_and_image_inputs_agree(small):
    params = small
    img = jax.random.randint(jax.random.key(1), (3, *SMALL), 0, 256).astype(jnp.uint8)
    out = N.apply(params, img)
    assert out["policy"].shape == (3, 6)
    assert out["value"].shape == out["lyapunov"].shape == (3,)
    flat = N.apply(params, img.reshape(3, -1).astype(jnp.float32))
    for k in out:
        np.testing.assert_allclose(np.asarray(out[k]), np.asarray(flat[k]), rtol=1e-5, atol=1e-5)
    single = N.apply(params, img[0])
    assert single["policy"].shape == (6,) and single["value"].shape == ()
    np.testing.assert_allclose(
        np.asarray(single["policy"]), np.asarray(out["policy"][0]), atol=1e-5
    )
    # input scaling: uint8 255 equals float 255, both divided by 255 inside
    feats = N.trunk(params, jnp.full(SMALL, 255, jnp.uint8))
    manual = N.trunk(params, jnp.full(SMALL, 255.0))
    np.testing.assert_allclose(np.asarray(feats), np.asarray(manual), rtol=1e-6)
    scaled = N.trunk(params, jnp.full(SMALL, 1.0) * 255.0 / 2.0)
    assert not np.allclose(np.asarray(scaled), np.asarray(feats))
    # near-uniform initial policy (gain 0.01)
    assert float(jnp.max(jnp.abs(out["policy"]))) < 0.5


def test_gradients_reach_every_parameter(small):
    params = small
    img = jax.random.uniform(jax.random.key(2), (2, *SMALL), minval=0, maxval=255)

    def loss(p):
        o = N.apply(p, img)
        return (
            jnp.sum(jax.nn.log_softmax(o["policy"])[:, 1])
            + jnp.sum(o["value"] ** 2)
            + jnp.sum(o["lyapunov"])
        )

    grads = jax.jit(jax.grad(loss))(params)
    for path, g in jax.tree_util.tree_leaves_with_path(grads):
        assert np.all(np.isfinite(np.asarray(g))), path
        assert float(jnp.max(jnp.abs(g))) > 0.0, path


def test_heads_subset_and_bad_input(small):
    shapes = jax.eval_shape(lambda k: N.init(k, 4, heads=("policy",)), jax.random.key(3))
    assert set(shapes) == {"trunk", "policy"} and shapes["policy"]["w"].shape == (512, 4)
    p = {k: small[k] for k in ("trunk", "policy")}
    assert set(N.apply(p, jnp.zeros(SMALL))) == {"policy"}
    with pytest.raises(ValueError, match="heads"):
        N.init(jax.random.key(0), 6, heads=("q",))
    with pytest.raises(ValueError, match="num_actions"):
        N.init(jax.random.key(0), 1)
    with pytest.raises(ValueError, match="too small"):
        N.init(jax.random.key(0), 6, in_shape=(20, 20, 4))
    with pytest.raises(ValueError, match="obs must be"):
        N.apply(p, jnp.zeros((36, 36, 3)))
