"""Host-side rendering of MJX rollouts with ``mujoco.Renderer``.

Headless: set ``MUJOCO_GL=egl`` (works on the project machines with Mesa's software EGL,
platform notes "Rendering") or ``osmesa`` before mujoco creates a GL context; this module
defaults ``MUJOCO_GL`` to ``egl`` if it is unset. Used by ``lyajax eval --render``.

    >>> frames = render_rollout(env, qpos_seq)            # [T, H, W, 3] uint8
    >>> save_video(frames, "run.gif", fps=env_fps(env))   # or .mp4 (needs imageio-ffmpeg)
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np


def _task(env: Any) -> Any:
    """The :class:`~envs_jax.mjx.base.MjxTask` of an env (through wrappers)."""
    inner = getattr(env, "unwrapped", env)
    task = getattr(inner, "sim", None)
    if task is None or not hasattr(task, "mj_model"):
        raise ValueError(f"render: {getattr(inner, 'name', inner)!r} is not an MJX env")
    return task


def env_fps(env: Any) -> float:
    """Real-time frame rate of an env's steps (1 / dt)."""
    return 1.0 / _task(env).dt


def render_rollout(
    env: Any,
    qpos: Any,
    *,
    mocap_pos: Any | None = None,
    width: int = 320,
    height: int = 240,
    camera: int | str = -1,
) -> np.ndarray:
    """Render a sequence of configurations to RGB frames.

    Args:
        env: an MJX env of this package (wrappers allowed).
        qpos: ``[T, nq]`` positions (list or array; e.g. ``states.sim.qpos`` of a rollout).
        mocap_pos: optional ``[T, nmocap, 3]`` mocap positions (Fetch).
        width, height: frame size in pixels (at most the model's offscreen buffer).
        camera: camera id or name; -1 = MuJoCo's free camera; ``"track"`` = a camera that
            follows the first body at three times the model's extent (a running robot
            stays in view).

    Returns:
        ``[T, height, width, 3]`` uint8 frames.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    model = _task(env).mj_model
    qpos = np.asarray(qpos, np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"render: qpos must have shape [T, {model.nq}], got {qpos.shape}")
    data = mujoco.MjData(model)
    if camera == "track":
        camera = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, camera)
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = 1
        camera.distance = 3.0 * float(model.stat.extent)
    frames = []
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        for t in range(qpos.shape[0]):
            data.qpos[:] = qpos[t]
            if mocap_pos is not None:
                data.mocap_pos[:] = np.asarray(mocap_pos[t])
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            frames.append(renderer.render().copy())
    return np.stack(frames)


def save_video(frames: np.ndarray, path: str, fps: float = 20.0) -> str:
    """Write ``[T, H, W, 3]`` uint8 frames to ``path`` (``.gif`` or ``.mp4``) with imageio.

    Raises:
        ValueError: unsupported extension or malformed frames.
    """
    import imageio

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"save_video: frames must be [T, H, W, 3] uint8, got {frames.shape}")
    ext = os.path.splitext(path)[1].lower()
    if ext == ".gif":
        imageio.mimsave(path, list(frames), duration=1000.0 / fps, loop=0)
    elif ext == ".mp4":
        imageio.mimsave(path, list(frames), fps=fps)
    else:
        raise ValueError(f"save_video: path must end in .gif or .mp4, got {path!r}")
    return path
