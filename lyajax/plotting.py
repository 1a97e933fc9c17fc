"""Learning-curve plots from run directories (matplotlib, Agg backend; no display needed).

Curves follow thesis Fig. 5-9 to 5-11 (§5-6-1): the mean over seeds of an evaluation
metric against training env steps (x-axis in thousands), with a shaded band of
±1 standard deviation over seeds ("the shaded areas standing for 1-sd confidence
intervals"). The thesis does not say whether the sd is the population or the sample
one; we use the population sd (``ddof=0``), so one seed gives a zero-width band.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lyajax import runs  # noqa: E402

DEFAULT_PANELS = ("eval/cost", "eval/return", "eval/safety_cost", "eval/length")


def mean_sd(table: dict[str, np.ndarray], metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and sd over seeds of ``metric`` at each env-step count.

    Args:
        table: columns of a ``metrics.csv`` (see :func:`lyajax.runs.read_metrics`).
        metric: a column name, e.g. ``"eval/cost"``.

    Returns:
        ``(env_steps [E], mean [E], sd [E])`` sorted by env steps; NaN values are
        ignored in the mean/sd of their step (a diverged seed does not hide the others).

    Raises:
        ValueError: ``metric`` is not a column (the message lists the columns).
    """
    if metric not in table:
        cols = [c for c in table if c not in ("seed", "env_steps", "sweep")]
        raise ValueError(f"--metric {metric!r} not in metrics.csv; columns: {', '.join(cols)}")
    steps = np.unique(table["env_steps"])
    mean = np.full(len(steps), np.nan)
    sd = np.full(len(steps), np.nan)
    for k, s in enumerate(steps):
        v = table[metric][table["env_steps"] == s]
        v = v[np.isfinite(v)]
        if len(v):
            mean[k], sd[k] = v.mean(), v.std()
    return steps, mean, sd


def band(ax, steps: np.ndarray, mean: np.ndarray, sd: np.ndarray, label: str) -> None:
    """Draw one mean curve with its ±1 sd band on ``ax`` (x in thousands of env steps)."""
    x = steps / 1000.0
    (line,) = ax.plot(x, mean, label=label, linewidth=1.5)
    ax.fill_between(x, mean - sd, mean + sd, color=line.get_color(), alpha=0.25, linewidth=0)


def series(run_dir: Path, table: dict[str, np.ndarray], label: str) -> list[tuple[str, dict]]:
    """``[(label, table)]``: the whole table, or one per grid point of a swept run (its
    ``sweep`` column; labels from ``config.json``'s ``sweep.labels``)."""
    if "sweep" not in table:
        return [(label, table)]
    try:
        names = runs.read_config(run_dir).get("sweep", {}).get("labels", [])
    except runs.RunDirError:
        names = []
    out = []
    for p in np.unique(table["sweep"]).astype(int):
        rows = table["sweep"] == p
        name = names[p] if p < len(names) else f"sweep {p}"
        out.append((f"{label} {name}".strip(), {k: v[rows] for k, v in table.items()}))
    return out


def _label(run_dir: Path, labels_seen: dict) -> str:
    try:
        cfg = runs.read_config(run_dir)
        label = str(cfg.get("algo", run_dir.name))
    except runs.RunDirError:
        label = run_dir.name
    if label in labels_seen:  # two runs of one algorithm: tell them apart by directory
        label = f"{label} ({run_dir.name})"
    labels_seen[label] = True
    return label


def plot_runs(
    run_dirs: Sequence[str | Path],
    out: str | Path,
    metric: str = "eval/cost",
    labels: Sequence[str] | None = None,
    title: str | None = None,
) -> Path:
    """Overlay ``metric`` of several runs (mean ± 1 sd over each run's seeds).

    Args:
        run_dirs: run directories holding ``metrics.csv`` (and ``config.json`` for labels).
        out: the image file to write (format from the suffix, e.g. ``.png``, ``.pdf``).
        metric: the column to plot.
        labels: legend entries; default: each run's algorithm name.
        title: figure title; default: the env name of the first run.

    Returns:
        The path written.
    """
    run_dirs = [Path(d) for d in run_dirs]
    if labels is not None and len(labels) != len(run_dirs):
        raise ValueError(f"{len(labels)} labels for {len(run_dirs)} run directories")
    fig, ax = plt.subplots(figsize=(6, 4))
    seen: dict = {}
    for k, d in enumerate(run_dirs):
        table = runs.read_metrics(d / runs.METRICS)
        label = labels[k] if labels is not None else _label(d, seen)
        for name, part in series(d, table, label):
            band(ax, *mean_sd(part, metric), label=name)
    if title is None:
        try:
            title = str(runs.read_config(run_dirs[0]).get("env", ""))
        except runs.RunDirError:
            title = ""
    _finish(ax, metric, title)
    return _save(fig, out)


def plot_run(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """One panel per evaluation metric of one run (``curves.png`` of ``lyajax train``)."""
    run_dir = Path(run_dir)
    table = runs.read_metrics(run_dir / runs.METRICS)
    panels = [m for m in DEFAULT_PANELS if m in table]
    panels += sorted(m for m in table if m.startswith("eval/") and m not in panels)
    panels = panels or [c for c in table if c not in ("seed", "env_steps", "sweep")][:1]
    cols = min(2, len(panels))
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.4 * rows), squeeze=False)
    try:
        cfg = runs.read_config(run_dir)
        name = f"{cfg.get('algo', '')} on {cfg.get('env', '')}, {len(cfg.get('seeds', []))} seeds"
    except runs.RunDirError:
        name = run_dir.name
    parts = series(run_dir, table, "")
    for ax, metric in zip(axes.flat, panels):
        for label, part in parts:
            band(ax, *mean_sd(part, metric), label=label or name)
        _finish(ax, metric, None)
        if len(parts) > 1:
            ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    fig.suptitle(f"{name} (mean ± 1 sd)")
    return _save(fig, out or run_dir / runs.CURVES)


def _finish(ax, metric: str, title: str | None) -> None:
    ax.set_xlabel("env steps (thousands)")
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    if ax.get_legend_handles_labels()[0] and title is not None:
        ax.legend()


def _save(fig, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    fig.tight_layout()
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(out)
    return out
