"""``lyajax eval --render FILE.gif``: one evaluated episode drawn frame by frame.

The episode (first selected seed, first condition, the evaluation's first episode key)
is re-run with its observations recorded, then drawn with matplotlib: CartPole as a
cart and pole seen from the side, Point-Circle as the point's path in the plane, every
other env as its observation components over time up to the current step. The GIF is
written with Pillow (matplotlib's ``PillowWriter``); an ``.mp4`` needs ``ffmpeg`` on
the PATH. MJX scenes are not rendered with MuJoCo's renderer here; they get the
observation strip chart too.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from lyajax.evaluation.protocols import Condition, disturbance_at, stack_conditions


def observations(loaded: Any, condition: Condition, key: jax.Array, deterministic=True):
    """``[T + 1, obs]`` observations of one episode (start state first) and its length."""
    env, horizon = loaded.env, int(loaded.env.max_steps)
    _, params = stack_conditions([condition], loaded.env_params)
    params = jax.tree.map(lambda x: jnp.asarray(x[0]), params)
    state_0 = jax.tree.map(lambda x: x[0], loaded.states)

    def episode(key):
        k_reset, k_phase, k_run = jax.random.split(key, 3)
        st = env.reset(k_reset, params)
        phase = jax.random.uniform(k_phase, (), minval=0.0, maxval=jnp.pi)

        def body(carry, k):
            st, alive = carry
            k_act, k_step = jax.random.split(k)
            a, _ = loaded.agent.act(k_act, state_0, st.obs, deterministic)
            d = disturbance_at(condition.disturbance, st.t, env.disturbance_direction(st, a),
                               phase, params.disturbance)  # fmt: skip
            nxt = env.step(k_step, st, a, params._replace(disturbance=d))
            st = jax.tree.map(lambda x, y: jnp.where(alive, y, x), st, nxt)
            return (st, alive & ~(nxt.terminated | nxt.truncated)), (st.obs, alive)

        _, (obs, alive) = jax.lax.scan(body, (st, jnp.asarray(True)),
                                       jax.random.split(k_run, horizon))  # fmt: skip
        return jnp.concatenate([st.obs[None], obs]), alive.sum()

    obs, length = jax.jit(episode)(key)
    return np.asarray(obs), int(length)


def _draw_cartpole(ax, obs: np.ndarray, t: int) -> None:
    import matplotlib.patches as mpatches

    x, theta = obs[t, 0], obs[t, 2]
    ax.set_xlim(x - 3.0, x + 3.0)
    ax.set_ylim(-0.6, 1.6)
    ax.axhline(0.0, color="0.6", lw=1)
    ax.add_patch(mpatches.Rectangle((x - 0.25, -0.1), 0.5, 0.2, color="tab:blue"))
    ax.plot([x, x + np.sin(theta)], [0.0, np.cos(theta)], color="tab:brown", lw=4)
    ax.set_title(f"t = {t}   x = {x:.2f} m   theta = {np.degrees(theta):.1f} deg")


def _draw_point_circle(ax, obs: np.ndarray, t: int) -> None:
    import matplotlib.patches as mpatches

    ax.plot(obs[: t + 1, 0], obs[: t + 1, 1], color="tab:blue")
    ax.plot(obs[t, 0], obs[t, 1], "o", color="tab:red")
    ax.add_patch(mpatches.Circle((0, 0), 15.0, fill=False, ls="--"))  # the target circle
    ax.set_xlim(-20, 20)
    ax.set_ylim(-20, 20)
    ax.set_aspect("equal")
    ax.set_title(f"t = {t}")


def _draw_series(ax, obs: np.ndarray, t: int) -> None:
    ax.plot(np.arange(t + 1), obs[: t + 1])
    ax.set_xlim(0, len(obs) - 1)
    lo, hi = float(obs.min()), float(obs.max())
    ax.set_ylim(lo - 0.05 * (hi - lo + 1e-6), hi + 0.05 * (hi - lo + 1e-6))
    ax.set_xlabel("step")
    ax.set_title(f"observation components, t = {t}")


def drawer(env_name: str):
    """The frame-drawing function of an env (see the module docstring)."""
    if env_name.startswith("cartpole"):
        return _draw_cartpole
    if env_name.startswith("point-circle"):
        return _draw_point_circle
    return _draw_series


def write_animation(path: str | Path, env_name: str, obs: np.ndarray, length: int,
                    fps: int = 30) -> Path:  # fmt: skip
    """Draw frames 0..length and write them to ``path`` (``.gif``, or ``.mp4`` with ffmpeg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    path = Path(path)
    if path.suffix not in (".gif", ".mp4"):
        raise ValueError(f"--render {path}: expected a .gif or .mp4 file name")
    if path.suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError(f"--render {path}: writing .mp4 needs ffmpeg on the PATH; use .gif")
    draw = drawer(env_name)
    fig, ax = plt.subplots(figsize=(5, 3.6))

    def frame(t):
        ax.clear()
        draw(ax, obs, t)

    anim = animation.FuncAnimation(fig, frame, frames=length + 1)
    writer = (
        animation.PillowWriter(fps=fps) if path.suffix == ".gif" else animation.FFMpegWriter(fps)
    )
    anim.save(str(path), writer=writer)
    plt.close(fig)
    return path
