"""Learning-curve plots from synthetic ``metrics.csv`` files (thesis Fig. 5-9 style)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lyajax import plotting, runs

PNG = b"\x89PNG\r\n\x1a\n"


def _run_dir(tmp_path, name, algo, offset, seeds=(0, 1, 2)):
    d = tmp_path / name
    d.mkdir()
    (d / runs.CONFIG).write_text(json.dumps({"algo": algo, "env": "cartpole-cost", "seeds": seeds}))
    log = runs.MetricsLog(d / runs.METRICS, seeds)
    steps = [1000, 2000, 3000]
    cost = np.array([[offset + s + k for k in range(3)] for s in seeds], np.float32)
    log.append({"eval/cost": cost, "eval/return": -cost, "eval/length": cost * 0 + 250}, steps)
    log.flush()
    return d


def test_mean_sd(tmp_path):
    d = _run_dir(tmp_path, "a", "lac", 10.0)
    table = runs.read_metrics(d / runs.METRICS)
    steps, mean, sd = plotting.mean_sd(table, "eval/cost")
    np.testing.assert_array_equal(steps, [1000, 2000, 3000])
    # seeds 0, 1, 2 give cost 10+s+k: mean 11+k, population sd sqrt(2/3)
    np.testing.assert_allclose(mean, [11, 12, 13])
    np.testing.assert_allclose(sd, np.sqrt(2 / 3) * np.ones(3), rtol=1e-6)
    with pytest.raises(ValueError, match="'eval/nope' not in metrics.csv; columns: eval/cost"):
        plotting.mean_sd(table, "eval/nope")


def test_mean_sd_ignores_nan():
    table = {
        "seed": np.array([0, 1, 0, 1.0]),
        "env_steps": np.array([1, 1, 2, 2.0]),
        "eval/cost": np.array([1.0, 3.0, np.nan, 5.0]),
    }
    _, mean, sd = plotting.mean_sd(table, "eval/cost")
    np.testing.assert_allclose(mean, [2.0, 5.0])
    np.testing.assert_allclose(sd, [1.0, 0.0])


def test_plot_run_and_overlay(tmp_path):
    a = _run_dir(tmp_path, "a", "lac", 0.0)
    b = _run_dir(tmp_path, "b", "sac", 5.0)
    curves = plotting.plot_run(a)
    assert curves == a / runs.CURVES and curves.read_bytes()[:8] == PNG
    out = plotting.plot_runs([a, b], tmp_path / "plots" / "lac_vs_sac.png")
    assert out.read_bytes()[:8] == PNG
    pdf = plotting.plot_runs([a, b], tmp_path / "o.pdf", metric="eval/return", labels=["x", "y"])
    assert pdf.read_bytes()[:4] == b"%PDF"
    with pytest.raises(ValueError, match="1 labels for 2 run directories"):
        plotting.plot_runs([a, b], tmp_path / "bad.png", labels=["x"])


def test_overlay_legend(tmp_path):
    a = _run_dir(tmp_path, "a", "lac", 0.0)
    b = _run_dir(tmp_path, "b", "lac", 5.0)
    import matplotlib.pyplot as plt

    saved = {}
    real_close = plt.close
    plt.close = lambda fig: saved.setdefault("fig", fig)  # keep the figure to inspect it
    try:
        plotting.plot_runs([a, b], tmp_path / "x.png")
    finally:
        plt.close = real_close
    ax = saved["fig"].axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["lac", "lac (b)"]
    assert ax.get_xlabel() == "env steps (thousands)"
    np.testing.assert_allclose(ax.lines[0].get_xdata(), [1, 2, 3])  # thousands
    assert len(ax.collections) == 2  # one shaded band per run
    real_close(saved["fig"])
