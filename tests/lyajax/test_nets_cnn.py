"""lyajax.nets_cnn: the Nature CNN's shapes, init scale, heads, gradients and input handling."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import nets_cnn as N

SMALL = (36, 36, 4)  # 36 -> 8 -> 3 -> 1: the same layers on a cheap input (fast tests)


@pytest.fixture(scope="module")
def params():
    """The thesis-sized network (84x84x4 input); its 3136x512 orthogonal init is the slow part."""
    return N.init(jax.random.key(0), 6)


@pytest.fixture(scope="module")
def small():
    return N.init(jax.random.key(4), 6, in_shape=SMALL)


def test_layer_shapes_follow_the_thesis(params):
    convs = params["trunk"]["conv"]
    assert [c["w"].shape for c in convs] == [(8, 8, 4, 32), (4, 4, 32, 64), (3, 3, 64, 64)]
    assert N.conv_output_size(84) == 7
    assert params["trunk"]["dense"]["w"].shape == (7 * 7 * 64, 512)
    assert params["policy"]["w"].shape == (512, 6)
    assert params["value"]["w"].shape == params["lyapunov"]["w"].shape == (512, 1)
    for leaf in jax.tree.leaves(params):
        assert leaf.dtype == jnp.float32


def test_orthogonal_init_with_baselines_gains(params):
    for c in params["trunk"]["conv"]:
        w = np.asarray(c["w"]).reshape(-1, c["w"].shape[-1])  # [kh*kw*in, out], tall
        np.testing.assert_allclose(w.T @ w, 2.0 * np.eye(w.shape[1]), atol=1e-4)
        assert not np.any(np.asarray(c["b"]))
    d = np.asarray(params["trunk"]["dense"]["w"])
    np.testing.assert_allclose(d.T @ d, 2.0 * np.eye(512), atol=1e-3)
    pol = np.asarray(params["policy"]["w"])
    np.testing.assert_allclose(pol.T @ pol, 1e-4 * np.eye(6), atol=1e-7)
    v = np.asarray(params["value"]["w"])
    assert float(np.sum(v * v)) == pytest.approx(1.0, rel=1e-4)


def test_apply_shapes_flat_and_image_inputs_agree(params):
    key = jax.random.key(1)
    img = jax.random.randint(key, (3, 84, 84, 4), 0, 256).astype(jnp.uint8)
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
    # input scaling: 255 everywhere equals 1.0 after the documented 1/255
    feats = N.trunk(params, jnp.full((84, 84, 4), 255, jnp.uint8))
    manual = N.trunk(params, jnp.full((84, 84, 4), 255.0))
    np.testing.assert_allclose(np.asarray(feats), np.asarray(manual), rtol=1e-6)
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

    grads = jax.grad(loss)(params)
    for path, g in jax.tree_util.tree_leaves_with_path(grads):
        assert np.all(np.isfinite(np.asarray(g))), path
        assert float(jnp.max(jnp.abs(g))) > 0.0, path


def test_heads_subset_and_bad_input():
    p = N.init(jax.random.key(3), 4, heads=("policy",), in_shape=SMALL)
    assert set(p) == {"trunk", "policy"}
    assert set(N.apply(p, jnp.zeros(SMALL))) == {"policy"}
    with pytest.raises(ValueError, match="heads"):
        N.init(jax.random.key(0), 6, heads=("q",))
    with pytest.raises(ValueError, match="num_actions"):
        N.init(jax.random.key(0), 1)
    with pytest.raises(ValueError, match="too small"):
        N.init(jax.random.key(0), 6, in_shape=(20, 20, 4))
    with pytest.raises(ValueError, match="obs must be"):
        N.apply(p, jnp.zeros((36, 36, 3)))
