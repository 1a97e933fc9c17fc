"""experiments/reduction.py: the summary and plot on hand-made actors, the --lambdas
settings and their per-setting files with the training replaced by a fake (fast), and the
whole --quick run (heavy: it compiles a full DDPG trainer)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import envs_jax  # noqa: F401  (first: its XLA:CPU flag before any JAX computation)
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


def test_parse_lambdas():
    assert reduction.parse_lambdas("0.1,1,0.1:0.5") == [(0.1, 0.1), (1.0, 1.0), (0.1, 0.5)]
    assert reduction.parse_lambdas("1,1") == [(1.0, 1.0)]  # the former one-pair form
    assert reduction.parse_lambdas("0:2") == [(0.0, 2.0)]
    for bad in ("", "x", "1:2:3", "-1", "inf", "0", "0:0", "1,,2"):
        with pytest.raises(ValueError):
            reduction.parse_lambdas(bad)
    assert reduction.tag((0.1, 0.1)) == "lam0.1_0.1" and reduction.tag((1.0, 1.0)) == "lam1_1"


def test_several_lambdas_in_one_program_one_file_each(tmp_path, monkeypatch):
    calls = []

    def fake_run(trainer, seeds, lambdas):  # variants [(0, 0), *lambdas] x seeds, no training
        calls.append(list(lambdas))
        v, s, e = 1 + len(lambdas), len(seeds), trainer.num_evals
        metrics = {m: np.arange(v * s * e, dtype=np.float32).reshape(v, s, e)
                   for m in reduction.METRICS}  # fmt: skip
        actors = _actors(s)
        actors = [{k: np.stack([a[0]] + [a[1]] * len(lambdas)) for k, a in layer.items()}
                  for layer in actors]  # fmt: skip
        return metrics, actors, {"compile_s": 0.0, "run_s": 0.0}

    monkeypatch.setattr(reduction, "run", fake_run)
    argv = ["--quick", "--seeds", "0,1", "--lambdas", "0.1,1:2", "--results", str(tmp_path)]
    assert reduction.main(argv) == 0
    assert calls == [[(0.1, 0.1), (1.0, 2.0)]]  # one call: one compiled program for both
    records = {}
    for name, lam in (("lam0.1_0.1", [0.1, 0.1]), ("lam1_2", [1.0, 2.0])):
        path = tmp_path / f"reduction_quick_{name}.json"
        records[name] = data = json.loads(path.read_text())
        assert data["variants"]["group_lasso"]["lambdas"] == lam
        assert data["variants"]["uncompressed"]["lambdas"] == [0.0, 0.0]
        assert data["timing"]["variants_in_program"] == 3
        assert (tmp_path / f"reduction_quick_{name}.png").stat().st_size > 10_000
    a, b = records["lam0.1_0.1"], records["lam1_2"]
    assert a["variants"]["uncompressed"] == b["variants"]["uncompressed"]  # shared baseline
    # each file holds its own setting's row of the variant axis (index 1 and 2)
    assert a["eval_curves"]["eval/cost"][1] != b["eval_curves"]["eval/cost"][1]
    assert sorted(p.name for p in tmp_path.glob("*.json")) == [
        "reduction_quick_lam0.1_0.1.json", "reduction_quick_lam1_2.json"]  # fmt: skip
    # off the default seeds: its own name, the default-size files stay as they are
    assert reduction.main(["--quick", "--seeds", "0", "--lambdas", "0.1", "--results",
                           str(tmp_path)]) == 0  # fmt: skip
    one = json.loads((tmp_path / "reduction_quick_lam0.1_0.1_1x1000.json").read_text())
    assert one["seeds"] == [0]
    assert json.loads((tmp_path / "reduction_quick_lam0.1_0.1.json").read_text()) == a
    with pytest.raises(SystemExit):
        reduction.main(["--quick", "--lambdas", "0:0", "--results", str(tmp_path)])


@pytest.mark.heavy
def test_quick_run(tmp_path):
    assert reduction.main(["--quick", "--results", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "reduction_quick_lam150_150.json").read_text())
    assert data["actor"] == [4, 256, 256, 256, 128, 1]
    assert data["variants"]["uncompressed"]["compression_middle_pct"] == [0.0, 0.0, 0.0]
    assert min(data["variants"]["group_lasso"]["compression_middle_pct"]) > 0.0
    assert np.isfinite(data["variants"]["group_lasso"]["mean"]["eval/cost"])
    assert (tmp_path / "reduction_quick_lam150_150.png").stat().st_size > 10_000
    with pytest.raises(SystemExit):
        reduction.main(["--quick", "--lambdas", "-1", "--results", str(tmp_path)])
