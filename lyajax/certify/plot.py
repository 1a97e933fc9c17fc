"""The certificate's figure: L along trajectories and the residual map on a 2-D slice."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

OBS_NAMES = {4: ("x", "x_dot", "theta", "theta_dot")}


def plot_certificate(path: Path, record: dict, arrays: dict, episodes: int = 10) -> Path:
    """Left: L(s_t) of the first seed's first ``episodes`` episodes (log scale when L > 0).
    Right (with the search): the expected residual on the slice through the median visited
    state, its zero contour, visited states and the search's maxima (red: violating)."""
    has_map = "slice_residual" in arrays
    fig, axes = plt.subplots(1, 2 if has_map else 1, figsize=(11 if has_map else 5.5, 4.2))
    axes = np.atleast_1d(axes)
    lyap, alive = arrays["lyapunov"][0], arrays["alive"][0].astype(bool)
    for e in range(min(episodes, lyap.shape[0])):
        t = np.flatnonzero(alive[e])
        axes[0].plot(t, lyap[e, t], lw=1)
    if np.all(lyap[alive] > 0):
        axes[0].set_yscale("log")
    seed = record["seeds"][0]
    axes[0].set(
        xlabel="step t",
        ylabel="L(s_t)",
        title=f"{record['algo']} seed {seed['seed']}: L along trajectories",
    )
    if has_map:
        ax = axes[1]
        dims = record["timing"]["slice_dims"]
        names = OBS_NAMES.get(arrays["obs"].shape[-1], None)
        label = (lambda d: names[d]) if names else (lambda d: f"obs[{d}]")
        res = arrays["slice_residual"][0]
        lim = float(np.nanmax(np.abs(res))) or 1.0
        mesh = ax.pcolormesh(
            arrays["slice_x"][0],
            arrays["slice_y"][0],
            res,
            cmap="RdBu_r",
            vmin=-lim,
            vmax=lim,
            shading="auto",
        )
        if np.nanmin(res) < 0 < np.nanmax(res):
            ax.contour(arrays["slice_x"][0], arrays["slice_y"][0], res, levels=[0.0], colors="k")
        fig.colorbar(mesh, ax=ax, label="E[L(s') - L(s) + alpha3 c]")
        obs = arrays["obs"][0][alive]
        pick = obs[:: max(1, len(obs) // 2000)]
        ax.scatter(pick[:, dims[0]], pick[:, dims[1]], s=1, c="0.4", alpha=0.3, label="visited")
        found, fres = arrays["found"][0], arrays["found_residual"][0]
        bad = fres > 0
        ax.scatter(
            found[~bad, dims[0]],
            found[~bad, dims[1]],
            s=12,
            marker="x",
            c="k",
            label="search maxima (projected)",
        )
        ax.scatter(
            found[bad, dims[0]], found[bad, dims[1]], s=18, marker="x", c="red", label="violating"
        )
        ax.set(
            xlabel=label(dims[0]),
            ylabel=label(dims[1]),
            title="residual on a slice (other dims: median visited)",
        )
        ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
