"""The Nature CNN of thesis §5-3-1 over plain parameter pytrees (no flax), with heads.

Trunk (Mnih et al. 2015, as the thesis describes it): conv 32 8x8 stride 4, conv 64 4x4
stride 2, conv 64 3x3 stride 1 (VALID padding), dense 512, each followed by ReLU. Heads, one
dense layer each on the shared 512 features (thesis: "the Lyapunov network and the value
network share the parameters [of] the policy network with additional one fully connected
layer each"): ``policy`` logits ``[n_actions]``, ``value`` ``[]``, ``lyapunov`` ``[]``.

Initialisation as OpenAI baselines' ``nature_cnn`` and PPO policies: orthogonal weights
(a conv kernel ``[kh, kw, in, out]`` orthogonalised as a ``[kh*kw*in, out]`` matrix) with gain
sqrt(2) in the trunk, 0.01 for the policy logits and 1 for the value and Lyapunov heads;
zero biases.

Input: an ``[..., 84, 84, 4]`` image or its flat ``[..., 28224]`` form (what ``pong-safe``
puts in ``state.obs``), of any dtype holding grey levels in [0, 255]; it is cast to float32
and divided by 255 here (``INPUT_SCALE``), so uint8 storage of observations is lossless.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp

from lyajax import nets

IN_SHAPE = (84, 84, 4)
CONVS = ((32, 8, 4), (64, 4, 2), (64, 3, 1))  # (filters, kernel, stride), thesis §5-3-1
HIDDEN = 512
INPUT_SCALE = 1.0 / 255.0
SQRT2 = math.sqrt(2.0)
HEAD_GAINS = {"policy": 0.01, "value": 1.0, "lyapunov": 1.0}
_DIMS = ("NHWC", "HWIO", "NHWC")


def conv_output_size(size: int) -> int:
    """Spatial size after the three VALID convolutions (84 -> 20 -> 9 -> 7)."""
    for _, k, s in CONVS:
        size = (size - k) // s + 1
    return size


def init(
    key: jax.Array,
    num_actions: int,
    heads: Sequence[str] = ("policy", "value", "lyapunov"),
    in_shape: tuple[int, int, int] = IN_SHAPE,
) -> dict:
    """Parameters ``{"trunk": {"conv": [3 x {w, b}], "dense": {w, b}}, <head>: {w, b}}``.

    Args:
        key: PRNG key.
        num_actions: number of discrete actions (policy logits); >= 2.
        heads: which of ``policy``, ``value``, ``lyapunov`` to build.
        in_shape: ``(height, width, channels)`` of one observation.

    Raises:
        ValueError: an unknown head, fewer than 2 actions, or an input too small for the convs.
    """
    bad = [h for h in heads if h not in HEAD_GAINS]
    if bad or not heads:
        raise ValueError(f"nets_cnn: heads must be a non-empty subset of {tuple(HEAD_GAINS)}")
    if "policy" in heads and int(num_actions) < 2:
        raise ValueError(f"nets_cnn: num_actions must be >= 2, got {num_actions}")
    h, w, c = in_shape
    if min(conv_output_size(h), conv_output_size(w)) < 1:
        raise ValueError(f"nets_cnn: input {in_shape} is too small for the Nature CNN")
    keys = jax.random.split(key, len(CONVS) + 1 + len(heads))
    conv, cin = [], c
    for k, (cout, size, _) in zip(keys, CONVS):
        wk = nets.orthogonal(k, (size, size, cin, cout), SQRT2)
        conv.append({"w": wk, "b": jnp.zeros((cout,), jnp.float32)})
        cin = cout
    flat = conv_output_size(h) * conv_output_size(w) * cin
    trunk = {"conv": conv, "dense": nets.dense_init(keys[3], flat, HIDDEN, "orthogonal", SQRT2)}
    params = {"trunk": trunk}
    for k, head in zip(keys[4:], heads):
        n_out = int(num_actions) if head == "policy" else 1
        params[head] = nets.dense_init(k, HIDDEN, n_out, "orthogonal", HEAD_GAINS[head])
    return params


def _as_images(params: dict, obs: jax.Array) -> tuple[jax.Array, tuple]:
    """``obs`` as ``[N, H, W, C]`` float32 in [0, 1] and its leading shape."""
    c = params["trunk"]["conv"][0]["w"].shape[2]
    obs = jnp.asarray(obs)
    if obs.ndim >= 3 and obs.shape[-1] == c and obs.shape[-3:] != ():
        lead, img = obs.shape[:-3], obs.shape[-3:]
    else:
        side = math.isqrt(obs.shape[-1] // c) if obs.ndim >= 1 and obs.shape[-1] % c == 0 else 0
        if obs.ndim < 1 or side * side * c != obs.shape[-1]:
            raise ValueError(
                f"nets_cnn: obs must be [..., H, W, {c}] or its flat [..., H*W*{c}] form, "
                f"got {obs.shape}"
            )
        lead, img = obs.shape[:-1], (side, side, c)
    x = obs.reshape((-1, *img)).astype(jnp.float32) * INPUT_SCALE
    return x, lead


def trunk(params: dict, obs: jax.Array) -> jax.Array:
    """Shared features ``[..., 512]`` of observations ``[..., 84, 84, 4]`` (or flat)."""
    x, lead = _as_images(params, obs)
    for layer, (_, _, stride) in zip(params["trunk"]["conv"], CONVS):
        x = jax.lax.conv_general_dilated(
            x, layer["w"], (stride, stride), "VALID", dimension_numbers=_DIMS
        )
        x = jax.nn.relu(x + layer["b"])
    x = x.reshape(x.shape[0], -1)
    dense = params["trunk"]["dense"]
    x = jax.nn.relu(x @ dense["w"] + dense["b"])
    return x.reshape((*lead, HIDDEN))


def apply(params: dict, obs: jax.Array) -> dict:
    """All heads: ``{"policy": [..., n_actions] logits, "value": [...], "lyapunov": [...]}``
    (only the heads present in ``params``)."""
    features = trunk(params, obs)
    out = {}
    for head in HEAD_GAINS:
        if head in params:
            y = features @ params[head]["w"] + params[head]["b"]
            out[head] = y if head == "policy" else y[..., 0]
    return out
