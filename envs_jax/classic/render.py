"""Matplotlib drawings of the classic envs, frame by frame, from their observations.

CartPole: the cart and pole seen from the side; Point-Circle: the point's path in the
plane with the target circle; every other env: its observation components over time.
A frame at step ``t`` is drawn from ``obs[: t + 1]`` (the path and the series need the
history). Used by the gymnasium adapter (``render_mode="rgb_array"``) and by
``lyajax eval --render``. Off-screen (Agg canvas): no display and no pyplot state.
"""

from __future__ import annotations

import numpy as np

FIGSIZE = (5.0, 3.6)  # inches; at matplotlib's default 100 dpi a frame is 360 x 500 pixels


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
    ax.set_xlim(0, max(len(obs) - 1, 1))
    lo, hi = float(obs.min()), float(obs.max())
    ax.set_ylim(lo - 0.05 * (hi - lo + 1e-6), hi + 0.05 * (hi - lo + 1e-6))
    ax.set_xlabel("step")
    ax.set_title(f"observation components, t = {t}")


def drawer(env_name: str):
    """The frame-drawing function ``draw(ax, obs, t)`` of an env (module docstring)."""
    if env_name.startswith("cartpole"):
        return _draw_cartpole
    if env_name.startswith("point-circle"):
        return _draw_point_circle
    return _draw_series


class Canvas:
    """One off-screen figure that draws frames of one env as ``[H, W, 3]`` uint8 arrays."""

    def __init__(self, env_name: str):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.draw = drawer(env_name)
        self.figure = Figure(figsize=FIGSIZE)
        self.canvas = FigureCanvasAgg(self.figure)
        self.ax = self.figure.add_subplot()

    def frame(self, obs: np.ndarray, t: int) -> np.ndarray:
        """The frame of step ``t`` (``obs``: ``[>= t + 1, obs_size]``)."""
        self.ax.clear()
        self.draw(self.ax, np.asarray(obs), t)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def drawn_frames(env_name: str, obs: np.ndarray, length: int) -> list[np.ndarray]:
    """Frames 0..length of one recorded episode (``obs``: ``[length + 1, obs_size]``)."""
    canvas = Canvas(env_name)
    return [canvas.frame(obs, t) for t in range(length + 1)]
