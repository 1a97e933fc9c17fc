"""The report stage of the learning-curve experiments on synthetic run directories: the
``.md`` table, the ``budget`` object and the ``--steps`` / ``--budget-reason`` options
(no training: ``harness.train`` is replaced by a writer of synthetic runs)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments import budgets, harness, learning, learning_args, tables
from experiments.catalog import CMDP_POINT_CIRCLE as EXP
from lyajax import algos, runs

VERSIONS = {"device": "gpu:NVIDIA H100 80GB HBM3", "jax": "0.4.99", "numpy": "2.9.0"}
STEPS = [200 * (k + 1) for k in range(10)]  # 10 evaluations: the last fifth is the last two
RETURN = np.array([[float(k) for k in range(9)] + [10.0], [2.0 * k for k in range(9)] + [14.0]])
COST = np.array([[0.0] * 8 + [6.0, 1.0], [0.0] * 8 + [4.0, 3.0]])  # seed means 5 then 2


def write_run(run_dir, algo, steps, finished=True, evals=10, env="point-circle", diverged=None):
    """config.json, metrics.csv (RETURN, COST over seeds 0 and 1) and, if finished,
    params.npz: what ``lyajax train`` leaves behind."""
    run_dir.mkdir(parents=True, exist_ok=True)
    config = {"algo": algo, "env": env, "sets": [], "steps": steps}
    runs.write_json(run_dir / runs.CONFIG, config | {"seeds": [0, 1], "versions": VERSIONS})
    log = runs.MetricsLog(run_dir / runs.METRICS, [0, 1])
    cols = {"eval/return": RETURN[:, :evals], "eval/safety_cost": COST[:, :evals]}
    if diverged is not None:  # an MJX task's per-chunk counts of diverged physics steps
        cols |= {"train/diverged": diverged[:, :evals], "eval/diverged": 0.0 * diverged[:, :evals]}
    log.append(cols, STEPS[:evals])
    log.flush()
    if finished:
        (run_dir / runs.PARAMS).write_bytes(b"")


def report(tmp_path, *extra):
    argv = ["--stage", "report", "--root", str(tmp_path / "r"), "--results", str(tmp_path)]
    assert learning.main(EXP, [*argv, *extra]) == 0
    data = json.loads((tmp_path / f"{EXP.name}.json").read_text())
    return data, (tmp_path / f"{EXP.name}.md").read_text()


def table_row(md, label):
    (line,) = [x for x in md.splitlines() if x.startswith(f"| {label} |")]
    return [c.strip() for c in line.strip("|").split("|")]


def test_table_holds_the_synthetic_numbers(tmp_path):
    write_run(tmp_path / "r" / "ppo", "ppo", None)
    data, md = report(tmp_path)
    cells = table_row(md, "ppo")
    assert cells[:5] == ["ppo", "ppo", "point-circle", "2", "2000 / 1000000"]
    # final return 10, 14: 12 ± 2; final cost 1, 3: 2 ± 1; seed-mean cost 5 then 2: max 5
    assert cells[5:8] == ["12 ± 2", "2 ± 1", "5"]
    assert cells[8] == tables.NONE  # not trained by this invocation
    c = data["runs"]["ppo"]["curves"]
    assert c["eval/return"]["final_mean"] == RETURN[:, -1].mean() == 12.0
    assert c["eval/safety_cost"]["final_sd"] == COST[:, -1].std() == 1.0
    assert c["eval/safety_cost"]["max_last_fifth"] == 5.0
    assert "device gpu:NVIDIA H100 80GB HBM3; jax 0.4.99; numpy 2.9.0" in md
    assert "UTC" in md.splitlines()[2] and md.splitlines()[0] == f"# {EXP.name}"
    assert "| run | algo | env | seeds | env steps (reached / budget) |" in md


def test_budget_object_has_the_thesis_default(tmp_path):
    write_run(tmp_path / "r" / "ppo", "ppo", None)
    write_run(tmp_path / "r" / "lsac", "lsac", None, finished=False, evals=4)
    data, md = report(tmp_path)
    thesis = algos.loop_config("ppo", "point-circle").total_steps
    assert data["runs"]["ppo"]["budget"] == {
        "steps": thesis,
        "thesis_steps": thesis,
        "reason": None,
    }
    lsac = data["runs"]["lsac"]["budget"]
    assert lsac == {"steps": 1_000_000, "thesis_steps": 1_000_000, "reason": None}
    assert table_row(md, "lsac")[4] == "800 / 1000000 (stopped early)"
    assert table_row(md, "lsac")[5] == "4.5 ± 1.5"  # returns 3 and 6 at the 4th evaluation


def test_a_finished_run_copied_without_its_weights_is_still_finished(tmp_path):
    # results fetched from another machine without the large .npz files: timing.json decides
    for label, done in (("ppo", True), ("lsac", False)):
        run_dir = tmp_path / "r" / label
        write_run(run_dir, label, None, finished=False, evals=4)
        runs.record_timing(run_dir, {"compile_s": 1.0, "run_s": 2.0, "finished": done})
    data, md = report(tmp_path)
    assert data["runs"]["ppo"]["finished"] and not data["runs"]["lsac"]["finished"]
    assert table_row(md, "ppo")[4] == "800 / 1000000"
    assert table_row(md, "lsac")[4] == "800 / 1000000 (stopped early)"


def test_runs_from_two_devices_are_named_with_their_device(tmp_path):
    write_run(tmp_path / "r" / "ppo", "ppo", None)
    write_run(tmp_path / "r" / "lsac", "lsac", None)
    config = json.loads((tmp_path / "r" / "lsac" / runs.CONFIG).read_text())
    config["versions"] = VERSIONS | {"device": "cpu:cpu"}
    runs.write_json(tmp_path / "r" / "lsac" / runs.CONFIG, config)
    _, md = report(tmp_path)
    assert "device cpu:cpu, gpu:NVIDIA H100 80GB HBM3;" in md
    assert "- devices: lsac on cpu:cpu; ppo on gpu:NVIDIA H100 80GB HBM3" in md
    assert "on the run's device (below)" in md
    write_run(tmp_path / "r" / "lsac", "lsac", None)  # back to one device: no such note
    _, md = report(tmp_path)
    assert "- devices:" not in md and "on the device of the header" in md


def fake_train(finished):
    def train(out, algo, env, sets, steps, seeds, extra=(), sweep=()):
        write_run(out, algo, steps, finished=finished, evals=10 if finished else 3)
        return 1.5

    return train


def test_steps_override_keeps_its_reason_for_a_later_report(tmp_path, monkeypatch):
    monkeypatch.setattr(harness, "train", fake_train(finished=True))
    root = ["--root", str(tmp_path / "r"), "--results", str(tmp_path)]
    argv = ["--runs", "sppo", "--steps", "2000", "--budget-reason", "CPU check", *root]
    assert learning.main(EXP, [*argv, "--stage", "train"]) == 0
    assert budgets.read(tmp_path / "r" / "sppo")["reason"] == "CPU check"
    data, md = report(tmp_path)  # a separate invocation
    thesis = algos.loop_config("sppo", "point-circle").total_steps
    want = {"steps": 2000, "thesis_steps": thesis, "reason": "CPU check"}
    assert data["runs"]["sppo"]["budget"] == want
    assert table_row(md, "sppo")[4] == f"2000 / 2000 (thesis {thesis})"
    assert "- budget of sppo: CPU check" in md


def test_time_limit_stop_is_the_reason_when_none_is_given(tmp_path, monkeypatch):
    monkeypatch.setattr(harness, "train", fake_train(finished=False))
    argv = ["--runs", "ppo", "--time-limit", "100", "--root", str(tmp_path / "r")]
    assert learning.main(EXP, [*argv, "--results", str(tmp_path)]) == 0
    data = json.loads((tmp_path / f"{EXP.name}.json").read_text())
    reason = data["runs"]["ppo"]["budget"]["reason"]
    assert reason == "stopped by --time-limit at 600 of 1000000 env steps"
    md = (tmp_path / f"{EXP.name}.md").read_text()
    assert table_row(md, "ppo")[8] != tables.NONE  # trained (fake) by this invocation


def test_fast_solver_trains_the_fast_variant_into_its_own_files(tmp_path, monkeypatch):
    from experiments.catalog import CMDP_HALFCHEETAH

    seen = []

    def train(out, algo, env, sets, steps, seeds, extra=(), sweep=()):
        seen.append(env)
        write_run(out, algo, steps, env=env)
        return 1.5

    monkeypatch.setattr(harness, "train", train)
    argv = ["--fast-solver", "--runs", "ppo,lsac", "--steps", "2000", "--budget-reason", "GPU"]
    argv += ["--root", str(tmp_path / "r"), "--results", str(tmp_path)]
    assert learning.main(CMDP_HALFCHEETAH, argv) == 0
    assert seen == ["halfcheetah-safe-fast", "halfcheetah-safe-fast"]
    # off the thesis budget: its own name, never the default-size result's
    data = json.loads((tmp_path / "cmdp_halfcheetah_fast_10x2000.json").read_text())
    assert {r["env"] for r in data["runs"].values()} == {"halfcheetah-safe-fast"}
    assert not (tmp_path / "cmdp_halfcheetah.json").exists()
    assert not (tmp_path / "cmdp_halfcheetah_fast.json").exists()


def test_runs_off_the_default_size_get_their_own_results_and_run_folders():
    parse = learning_args.parse
    assert learning.size_name(EXP, parse(EXP, [])) == ""
    assert learning.size_name(EXP, parse(EXP, ["--seeds", "0-3"])) == "_4seeds"
    assert learning.size_name(EXP, parse(EXP, ["--seeds", "4-7"])) == "_seeds4-7"
    steps = ["--steps", "1000", "--budget-reason", "CPU"]
    assert learning.size_name(EXP, parse(EXP, ["--seeds", "0-3", *steps])) == "_4x1000"
    assert learning.size_name(EXP, parse(EXP, ["--seeds", "2,5", *steps])) == "_2x1000_seeds2_5"


def test_diverged_steps_are_summed_over_chunks_and_seeds(tmp_path):
    counts = np.zeros((2, 10))
    counts[0, 3], counts[1, 9] = 2.0, 5.0
    write_run(tmp_path / "r" / "ppo", "ppo", 2000, diverged=counts)
    write_run(tmp_path / "r" / "sppo", "sppo", 2000)  # a classic env: nothing counted
    data, md = report(tmp_path)
    assert data["runs"]["ppo"]["diverged"] == {"train": 7.0, "eval": 0.0}
    assert data["runs"]["sppo"]["diverged"] is None
    assert "- diverged physics steps (train / eval, all seeds): ppo 7 / 0\n" in md


def test_fast_solver_is_refused_for_an_env_without_a_fast_variant(capsys):
    with pytest.raises(SystemExit):
        learning.main(EXP, ["--fast-solver", "--runs", "ppo"])
    assert "--fast-solver: no -fast variant of point-circle" in capsys.readouterr().err


def test_steps_without_reason_is_refused(capsys):
    with pytest.raises(SystemExit):
        learning.main(EXP, ["--steps", "5000"])
    assert "--steps needs --budget-reason" in capsys.readouterr().err


def test_three_significant_digits():
    assert [tables.sig3(x) for x in (12345.6, 0.012345, 2.0, -1.0e6, 999.9)] == [
        "12300",
        "0.0123",
        "2",
        "-1000000",
        "1000",
    ]
    assert tables.sig3(None) == tables.NONE


def test_sweep_points_are_rows_with_the_declared_budget(tmp_path):
    from experiments.catalog import ABLATION_ALPHA3 as exp

    d = tmp_path / "r" / "lac"
    d.mkdir(parents=True)
    config = {"algo": "lac", "env": "cartpole-cost", "sets": [], "steps": 600_000}
    sweep = {"labels": ["alpha3=0.1", "alpha3=0.3"]}
    runs.write_json(d / runs.CONFIG, config | {"seeds": [0], "sweep": sweep})
    log = runs.MetricsLog(d / runs.METRICS, [0, 0], sweep=[0, 1])  # members: point x seed
    log.append({"eval/cost": np.array([[4.0, 2.0], [8.0, 6.0]])}, [300_000, 600_000])
    log.flush()
    (d / runs.PARAMS).write_bytes(b"")
    argv = ["--stage", "report", "--root", str(tmp_path / "r"), "--results", str(tmp_path)]
    assert learning.main(exp, argv) == 0
    md = (tmp_path / f"{exp.name}.md").read_text()
    # one seed per point: sd 0; last fifth of 2 evals is the last one; no lagrange column
    assert table_row(md, "lac alpha3=0.1")[3:8] == ["1", "600000 / 600000", "2 ± 0", "—", "2"]
    assert table_row(md, "lac alpha3=0.3")[5] == "6 ± 0"
    assert "device unknown; jax unknown; numpy unknown" in md


def test_a_report_that_finds_no_run_writes_nothing_and_names_the_sized_folders(tmp_path):
    (tmp_path / f"{EXP.name}_4x1000").mkdir()  # a run folder of a smaller run beside it
    earlier = tmp_path / f"{EXP.name}.json"
    earlier.write_text('{"runs": {"ppo": {}}}')
    argv = ["--stage", "report", "--root", str(tmp_path / EXP.name), "--results", str(tmp_path)]
    with pytest.raises(SystemExit) as err:
        learning.main(EXP, argv)
    msg = str(err.value)
    assert f"no trained run under {tmp_path / EXP.name}" in msg
    assert f"beside it: {EXP.name}_4x1000" in msg and "nothing was written" in msg
    assert earlier.read_text() == '{"runs": {"ppo": {}}}'
    assert not (tmp_path / f"{EXP.name}.md").exists()


def test_a_report_of_some_runs_keeps_the_earlier_rows_of_the_others(tmp_path):
    write_run(tmp_path / "r" / "ppo", "ppo", 2000)
    first, _ = report(tmp_path)
    (tmp_path / "r" / "ppo" / runs.METRICS).unlink()  # trained elsewhere next time
    write_run(tmp_path / "r" / "sppo", "sppo", 2000)
    data, md = report(tmp_path)
    assert set(data["runs"]) == {"ppo", "sppo"}
    assert data["runs"]["ppo"] == first["runs"]["ppo"] | {"kept": True}
    assert "kept" not in data["runs"]["sppo"]
    assert table_row(md, "ppo")[5] == "12 ± 2"
    assert "- kept from the earlier report (no run folder this time): ppo\n" in md


def test_an_unreadable_earlier_report_is_not_overwritten(tmp_path):
    write_run(tmp_path / "r" / "ppo", "ppo", 2000)
    earlier = tmp_path / f"{EXP.name}.json"
    earlier.write_text("{truncated")
    with pytest.raises(SystemExit, match="the earlier report is unreadable"):
        report(tmp_path)
    assert earlier.read_text() == "{truncated"


def write_cost_run(run_dir, scale):
    """A finished CartPole-cost run (eval/cost = scale x RETURN, full-length episodes)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    config = {"algo": "lac", "env": "cartpole-cost", "sets": [], "steps": 600000}
    runs.write_json(run_dir / runs.CONFIG, config | {"seeds": [0, 1], "versions": VERSIONS})
    log = runs.MetricsLog(run_dir / runs.METRICS, [0, 1])
    log.append({"eval/cost": scale * RETURN, "eval/length": 0 * RETURN + 250.0}, STEPS)
    log.flush()
    (run_dir / runs.PARAMS).write_bytes(b"")


def test_a_shared_run_without_its_folder_is_read_from_its_modules_report(tmp_path):
    from experiments.catalog import ABLATION_LYAPUNOV, MDP_CARTPOLE

    write_cost_run(tmp_path / "m" / "lac-value", 1.0)
    write_cost_run(tmp_path / "m" / "lac-cost", 3.0)
    base = ["--stage", "report", "--results", str(tmp_path)]
    assert learning.main(MDP_CARTPOLE, [*base, "--root", str(tmp_path / "m")]) == 0
    write_cost_run(tmp_path / "a" / "horizon-5", 2.0)  # the only run trained with it
    write_cost_run(tmp_path / "a" / "cost", 5.0)  # a folder beats the other report
    assert learning.main(ABLATION_LYAPUNOV, [*base, "--root", str(tmp_path / "a")]) == 0
    data = json.loads((tmp_path / "ablation_lyapunov.json").read_text())
    md = (tmp_path / "ablation_lyapunov.md").read_text()
    assert set(data["runs"]) == {"value", "cost", "horizon-5"}
    assert data["runs"]["value"]["from"] == "mdp_cartpole.json (lac-value)"
    assert data["runs"]["value"]["curves"]["eval/cost"]["final_mean"] == 12.0
    assert data["runs"]["cost"]["curves"]["eval/cost"]["final_mean"] == 60.0
    assert "from" not in data["runs"]["cost"] and "kept" not in data["runs"]["horizon-5"]
    assert table_row(md, "value")[5] == "12 ± 2"
    assert "- from another module's report: value mdp_cartpole.json (lac-value)\n" in md
    assert "kept from the earlier report" not in md
