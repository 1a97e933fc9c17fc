"""The Table 5-4 experiment end to end at --quick size (CPU), and its resumability."""

from __future__ import annotations

import argparse
import json

from experiments import harness, table_5_4


def test_quick_run_writes_tables_and_resumes(tmp_path):
    root, results = tmp_path / "runs", tmp_path / "results"
    argv = ["--quick", "--variants", "lac", "--root", str(root), "--results", str(results)]
    assert table_5_4.main(argv) == 0
    data = json.loads((results / "table_5_4_quick.json").read_text())
    lac = data["variants"]["lac"]
    assert set(lac["protocols"]) == {"thesis", "lacpaper", "oneseed"}
    rows = lac["protocols"]["thesis"]["rows"]
    assert set(rows) == {"0", "100", "200"}
    assert rows["200"]["death_env"]["mean"] >= rows["0"]["death_env"]["mean"]
    for r in rows.values():  # 20 deg is tighter than the env's 40 deg: never fewer deaths
        assert r["death_20deg"]["mean"] >= r["death_env"]["mean"]
        assert r["episodes"] == 2 * 4
    assert lac["protocols"]["oneseed"]["seeds"] == [0]
    assert lac["training"]["lambda_at_upper_clip"] >= 0.0
    md = (results / "table_5_4_quick.md").read_text()
    assert "| 100 | 27.6 |" in md  # the thesis's LAC number beside ours
    assert (results / "table_5_4_quick.png").stat().st_size > 10_000
    stamp = (root / "lac" / "metrics.csv").stat().st_mtime_ns
    assert table_5_4.main(argv) == 0  # second call: nothing retrained or re-evaluated
    assert (root / "lac" / "metrics.csv").stat().st_mtime_ns == stamp


def test_report_keeps_variants_whose_runs_are_elsewhere(tmp_path):
    # the committed table was trained over several GPU calls whose run directories are not
    # in the checkout: a report over an empty root keeps every variant of the old JSON
    from pathlib import Path

    from experiments import table_5_4_report as report

    committed = Path(table_5_4.__file__).parent / "results" / "table_5_4.json"
    old = json.loads(committed.read_text())["variants"]
    (tmp_path / "table_5_4.json").write_text(committed.read_text())
    report.write(tmp_path / "no_runs", tmp_path, "table_5_4", table_5_4.variants())
    new = json.loads((tmp_path / "table_5_4.json").read_text())["variants"]
    assert new == old
    assert list(new)[:3] == ["lac", "lac-3e5", "lac-3e5.rerun1"]  # a rerun beside its base
    md = (tmp_path / "table_5_4.md").read_text()
    assert all(f"| {name} |" in md for name in old)


def test_a_variant_not_started_after_a_stop_is_not_evaluated(tmp_path, monkeypatch, capsys):
    """After a stopped training (SIGTERM) the next variant trains nothing; its evaluation is
    skipped with a message instead of failing on the missing run directory."""
    monkeypatch.setattr(harness, "_STOPPED", True)
    args = argparse.Namespace(root=tmp_path, quick=True, seeds="0-1")
    name = "sac-detcollect"
    table_5_4.run_variant(name, table_5_4.variants()[name], args, {"train", "eval"})
    assert f"{name}: not trained, so not evaluated" in capsys.readouterr().err
    assert not (tmp_path / name).exists()
