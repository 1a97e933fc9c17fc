"""experiments/reduction.py: the summary and plot on hand-made actors (fast), and the
whole --quick run (heavy: it compiles a full DDPG trainer)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments import reduction


def _actors(seeds=2):
    rng = np.random.default_rng(0)
    sizes = [4, *reduction.ACTOR, 1]
    actors = []
    for i, o in zip(sizes[:-1], sizes[1:], strict=True):
        w = rng.normal(0, 0.1, (2, seeds, i, o)).astype(np.float32)
        w[1, :, :, : o // 2] = 0.0  # the compressed variant: half of the columns zero
        actors.append({"w": w, "b": np.zeros((2, seeds, o), np.float32)})
    return actors


def test_summary_and_weight_plot(tmp_path):
    metrics = {m: np.arange(2 * 2 * 3, dtype=np.float32).reshape(2, 2, 3)
               for m in reduction.METRICS}  # fmt: skip
    out = reduction.summarise(metrics, _actors(), [0, 1], (0.1, 0.2))
    assert out["uncompressed"]["compression_middle_pct"] == [0.0, 0.0, 0.0]
    assert out["group_lasso"]["compression_middle_pct"] == [50.0, 50.0, 50.0]
    assert out["group_lasso"]["lambdas"] == [0.1, 0.2]
    assert out["group_lasso"]["seeds"][1]["eval/cost"] == 11.0  # last eval of [1, 1]
    assert len(out["group_lasso"]["seeds"][0]["compression_per_layer"]) == 5
    png = reduction.plot(tmp_path / "w.png", _actors())
    assert png.stat().st_size > 10_000


@pytest.mark.heavy
def test_quick_run(tmp_path):
    assert reduction.main(["--quick", "--results", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "reduction_quick.json").read_text())
    assert data["actor"] == [4, 256, 256, 256, 128, 1]
    assert data["variants"]["uncompressed"]["compression_middle_pct"] == [0.0, 0.0, 0.0]
    assert min(data["variants"]["group_lasso"]["compression_middle_pct"]) > 0.0
    assert np.isfinite(data["variants"]["group_lasso"]["mean"]["eval/cost"])
    assert (tmp_path / "reduction_quick.png").stat().st_size > 10_000
    with pytest.raises(SystemExit):
        reduction.main(["--quick", "--lambdas", "1", "--results", str(tmp_path)])
