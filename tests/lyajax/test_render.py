"""``lyajax eval --render``: the recorded episode, drawn frames, MuJoCo frames, files."""

from __future__ import annotations

import os
import subprocess
import sys
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
from PIL import Image
from test_evaluation import Line, towards_zero

from lyajax.evaluation import protocols as P
from lyajax.evaluation import render
from lyajax.evaluation.episodes import run_episode


def _loaded(limit=100.0):
    env = Line()
    params = env.default_params()._replace(limit=jnp.float32(limit))
    agent = SimpleNamespace(act=towards_zero)
    return SimpleNamespace(
        env=env, env_params=params, states=jnp.zeros(1), agent=agent, env_name="line"
    )


def test_recorded_episode_matches_the_evaluation():
    loaded = _loaded(limit=5.0)
    cond = P.grid([("push", {}, P.make_disturbance(impulse=6.0, impulse_at=8))], [])[0]
    key = jax.random.key(2)
    obs, qpos, length = render.observations(loaded, cond, key)
    rec = run_episode(
        loaded.env,
        loaded.env_params,
        towards_zero,
        None,
        cond.disturbance,
        key,
        loaded.env.max_steps,
    )
    assert (
        length == int(rec.length) == 9
    )  # x settles at 0.5; the push at t = 8 (step 9) takes it to 6.5 > 5
    assert obs.shape == (51, 2) and qpos.shape == (51, 0)
    assert obs[0, 0] == 3.0 and abs(obs[length, 0]) > 5.0  # start state, then the terminal one
    np.testing.assert_array_equal(
        obs[length + 1 :], np.repeat(obs[length : length + 1], 50 - length, 0)
    )


def test_drawn_gif_has_one_frame_per_step(tmp_path):
    obs = np.stack([np.linspace(0, 1, 6), np.zeros(6)], axis=1)
    frames = render.drawn_frames("line", obs, 5)
    path = render.write_frames(tmp_path / "a.gif", frames)
    with Image.open(path) as im:
        assert im.n_frames == 6
    cart = render.drawn_frames("cartpole-cost", np.zeros((3, 4)), 2)
    assert cart[0].shape[2] == 3 and not np.array_equal(cart[0], frames[0])


def test_mujoco_tracking_frames_follow_qpos():
    code = """
import numpy as np, envs_jax
from envs_jax.mjx.render import render_rollout
from lyajax.evaluation import render
env, _ = envs_jax.make("halfcheetah-safe-fast")
assert render.is_mjx(env) and not render.is_mjx(envs_jax.make("cartpole-cost")[0])
model = env.unwrapped.sim.mj_model
q = np.tile(model.qpos0, (3, 1)); q[1, 2] = 0.8; q[2, 0] = 5.0   # pitched; moved 5 m ahead
frames = render_rollout(env, q, camera="track")
free = render_rollout(env, q[2:], camera=-1)
assert frames.shape == (3, 240, 320, 3) and frames.dtype == np.uint8
assert not np.array_equal(frames[0], frames[1])
assert not np.array_equal(frames[2], free[0])   # the tracking camera moved with the body
print("ok")
"""
    env = dict(os.environ, MUJOCO_GL="egl")
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]
