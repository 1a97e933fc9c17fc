"""``python -m experiments.eval_rounding``: where one seed's program and the vmapped-over-seeds
program of a deterministic evaluation part."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments import eval_rounding
from tests.lyajax.test_certify_cli import untrained_run


def test_divergence_finds_the_first_differing_step_and_the_growth_after_it():
    a = np.zeros((120, 3))
    b = a.copy()
    b[7, 1] = 1e-7
    b[17, 2] = -0.5
    b[57:, 0] = 2.0
    out = eval_rounding.divergence(a, b)
    assert out["first_step"] == 7 and out["first_diff"] == pytest.approx(1e-7)
    assert out["diff_after_10"] == 0.5 and out["diff_after_50"] == 2.0
    assert out["diff_after_100"] == 2.0
    assert eval_rounding.divergence(a[:60], b[:60])["diff_after_100"] is None  # past the end
    same = eval_rounding.divergence(a, a)
    assert same["first_step"] is None and same["diff_after_50"] == 0.0


def test_episode_length_counts_to_the_first_end():
    assert eval_rounding.episode_length(np.array([0, 0, 1, 0, 1], bool)) == 3
    assert eval_rounding.episode_length(np.zeros(8, bool)) == 8


def test_a_run_directory_gets_one_comparison_per_seed(tmp_path, capsys):
    run = untrained_run(tmp_path / "lac", seeds=(0, 3))
    out_file = tmp_path / "er.json"
    assert eval_rounding.main([str(run), "--steps", "30", "--out", str(out_file)]) == 0
    out = json.loads(out_file.read_text())
    assert out["env"] == "cartpole-cost" and out["steps"] == 30
    assert [s["seed"] for s in out["seeds"]] == [0, 3]
    for s in out["seeds"]:
        assert 1 <= s["length_alone"] <= 30 and 1 <= s["length_vmapped"] <= 30
        if s["first_step"] is None:  # bit-identical programs end their episodes together
            assert s["length_alone"] == s["length_vmapped"] and s["first_diff"] == 0.0
        else:
            assert 0 <= s["first_step"] < 30 and s["first_diff"] > 0
    assert "seed 3: first difference at step" in capsys.readouterr().out


def test_bad_input_names_the_problem(tmp_path, capsys):
    with pytest.raises(SystemExit):
        eval_rounding.main([str(tmp_path / "none")])
    assert "none" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        eval_rounding.main([str(tmp_path), "--steps", "0"])
    assert "--steps must be >= 1" in capsys.readouterr().err
