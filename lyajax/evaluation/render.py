"""``lyajax eval --render FILE.gif``: one evaluated episode drawn frame by frame.

The episode (first selected seed, first condition, the evaluation's first episode key)
is re-run with its observations (and, for MuJoCo tasks, its ``qpos``) recorded, then drawn:
MuJoCo tasks with MuJoCo's own offscreen renderer (``mujoco.Renderer``, a camera tracking
the robot's first body; set ``MUJOCO_GL=egl`` on a machine without a display -- ``lyajax
eval --render`` sets it when unset), CartPole with matplotlib as a cart and pole seen from
the side, Point-Circle as the point's path in the plane, every other env as its
observation components over time. ``.gif`` is written with Pillow; ``.mp4`` needs
``ffmpeg`` on the PATH.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from lyajax.evaluation.episodes import episode_start, perturbed_step
from lyajax.evaluation.protocols import Condition, stack_conditions
from lyajax.rollout import eval_horizon


def _qpos(sim: Any) -> jax.Array:
    """The MuJoCo ``qpos`` inside an env's ``sim`` (``mjx.Data`` or a tuple starting with one)."""
    data = sim[0] if isinstance(sim, tuple) and sim else sim
    return jnp.asarray(getattr(data, "qpos", jnp.zeros((0,), jnp.float32)))


def is_mjx(env: Any) -> bool:
    """Whether ``env`` is an MJX task (it holds a CPU ``mujoco.MjModel`` to render with)."""
    return hasattr(getattr(getattr(env, "unwrapped", env), "sim", None), "mj_model")


def observations(loaded: Any, condition: Condition, key: jax.Array, deterministic=True):
    """``(obs [T + 1, obs], qpos [T + 1, nq], length)`` of one episode, start state first."""
    env, horizon = loaded.env, eval_horizon(loaded.env)
    _, params = stack_conditions([condition], loaded.env_params)
    params = jax.tree.map(lambda x: jnp.asarray(x[0]), params)
    state_0 = jax.tree.map(lambda x: x[0], loaded.states)

    def episode(key):
        st, phase, k_run = episode_start(env, params, key)

        def body(carry, k):
            st, alive = carry
            nxt = perturbed_step(
                env,
                params,
                loaded.agent.act,
                state_0,
                condition.disturbance,
                phase,
                st,
                k,
                deterministic,
            )
            new = jax.tree.map(lambda x, y: jnp.where(alive, y, x), st, nxt)
            ended = nxt.terminated | nxt.truncated
            return (new, alive & ~ended), (new.obs, _qpos(new.sim), alive)

        keys = jax.random.split(k_run, horizon)
        _, (obs, qpos, alive) = jax.lax.scan(body, (st, jnp.asarray(True)), keys)
        first = (st.obs[None], _qpos(st.sim)[None])
        return jnp.concatenate([first[0], obs]), jnp.concatenate([first[1], qpos]), alive.sum()

    obs, qpos, length = jax.jit(episode)(key)
    return np.asarray(obs), np.asarray(qpos), int(length)


def drawn_frames(env_name: str, obs: np.ndarray, length: int) -> list[np.ndarray]:
    """Frames 0..length drawn with matplotlib (:mod:`envs_jax.classic.render`, which the
    gymnasium adapter's ``render_mode="rgb_array"`` draws with too)."""
    from envs_jax.classic.render import drawn_frames as draw

    return draw(env_name, obs, length)


def check_path(path: str | Path) -> Path:
    """``path`` if it can be written (``.gif``, or ``.mp4`` with ffmpeg), else ValueError."""
    path = Path(path)
    if path.suffix not in (".gif", ".mp4"):
        raise ValueError(f"--render {path}: expected a .gif or .mp4 file name")
    if path.suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError(f"--render {path}: writing .mp4 needs ffmpeg on the PATH; use .gif")
    return path


def write_frames(path: str | Path, frames: list[np.ndarray], fps: int = 30) -> Path:
    """Write RGB frames as a GIF (Pillow) or an MP4 (ffmpeg)."""
    path = check_path(path)
    if path.suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=1000 // fps, loop=0)
        return path
    h, w = frames[0].shape[:2]
    cmd = [
        "ffmpeg",
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w}x{h}",
        "-r",
        str(fps),
        "-i",
        "-",
        "-pix_fmt",
        "yuv420p",
        str(path),
    ]
    subprocess.run(cmd, input=b"".join(f.tobytes() for f in frames), check=True)
    return path


def render_episode(
    path: str | Path, loaded: Any, condition: Condition, key: jax.Array, deterministic: bool = True
) -> Path:
    """Re-run one episode and write it to ``path`` (MuJoCo scene or matplotlib drawing)."""
    obs, qpos, length = observations(loaded, condition, key, deterministic)
    if is_mjx(loaded.env):
        from envs_jax.mjx.render import env_fps, render_rollout

        frames = render_rollout(loaded.env, qpos[: length + 1], camera="track")
        return write_frames(path, list(frames), fps=round(env_fps(loaded.env)))
    return write_frames(path, drawn_frames(loaded.env_name, obs, length))
