"""``python -m experiments.batch``: the jobs file, the time budget, the record and the bundle."""

from __future__ import annotations

import json
import os
import sys
import tarfile
import time
from pathlib import Path

import pytest

from experiments import batch


def test_jobs_file_lines_become_jobs_of_five_kinds():
    text = """
    # a comment, then a blank line

    mdp_cartpole --runs lac-value   # trailing comment
    train runs/cli/a --algo lac --env cartpole-cost
    run crm_cost --seeds 0-4
    certify runs/mdp_cartpole/lac-value --slice 0,1
    report mdp_cartpole --runs lac-value
    """
    jobs = batch.parse_jobs(text)
    assert [(j.line, j.kind, j.name) for j in jobs] == [
        (4, "module", "mdp_cartpole"),
        (5, "train", "runs/cli/a"),
        (6, "run", "crm_cost"),
        (7, "certify", "runs/mdp_cartpole/lac-value"),
        (8, "report", "mdp_cartpole"),
    ]
    assert jobs[0].args == ("--runs", "lac-value")
    assert jobs[3].args == ("--slice", "0,1")
    # a script without --stage / --time-limit: its own command line, nothing added
    assert jobs[2].command(300.0)[1:] == ["-m", "experiments.crm_cost", "--seeds", "0-4"]
    assert jobs[2].run_dirs() == []


@pytest.mark.parametrize(
    "text, words",
    [
        ("mdp_cartpol --runs x", ["line 1", "unknown experiment module 'mdp_cartpol'"]),
        ("\n\ncertify", ["line 3", "'certify' needs a target"]),
        ("report nope", ["line 1", "unknown experiment module 'nope'"]),
        ("run crm_cots", ["line 1", "unknown experiment script 'crm_cots'", "crm_cost"]),
        ("run batch x", ["line 1", "unknown experiment script 'batch'"]),
        ("crm_cost --seeds 0-4", ["line 1", "unknown experiment module 'crm_cost'"]),
        ("# nothing\n", ["no job"]),
    ],
)
def test_bad_jobs_files_are_refused_with_the_line(text, words):
    with pytest.raises(ValueError) as err:
        batch.parse_jobs(text)
    for w in words:
        assert w in str(err.value)


def test_known_modules_are_the_learning_curve_scripts():
    mods = batch.known_modules()
    assert {"mdp_cartpole", "cmdp_ant", "cpo_halfcheetah", "pong_safe", "parallel_envs"} <= mods
    # no --stage train / --time-limit there, or not a script at all
    assert not mods & {"table_5_4", "crm_cost", "batch", "harness", "catalog", "learning"}


@pytest.mark.parametrize("name", ["classic.txt", "mujoco.txt"])
def test_the_shipped_jobs_files_parse(name):
    path = Path(batch.__file__).parent / "jobs" / name
    jobs = batch.parse_jobs(path.read_text())
    modules = {j.name for j in jobs if j.kind == "module"}
    assert {j.name for j in jobs if j.kind == "report"} <= modules


def test_commands_get_the_time_limit_and_a_train_job_resumes_an_existing_run(tmp_path):
    (module,) = batch.parse_jobs("cmdp_cartpole --runs lsac --seeds 0-1")
    cmd = module.command(123.4)
    assert cmd[1:4] == ["-m", "experiments.cmdp_cartpole", "--stage"]
    assert cmd[-2:] == ["--time-limit", "123"]
    out = tmp_path / "run"
    (train,) = batch.parse_jobs(f"train {out} --algo lac --env cartpole-cost")
    assert train.command(50)[3:7] == ["train", "--out", str(out), "--algo"]
    out.mkdir()
    (out / "config.json").write_text("{}")
    assert train.command(50)[3:6] == ["train", "--resume", str(out)]
    assert "--algo" not in train.command(50)  # the run keeps its own settings
    (report,) = batch.parse_jobs("report mdp_cartpole --runs sac")
    assert "--time-limit" not in report.command(None)


def test_the_bundle_leaves_out_weight_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "runs" / "mdp_cartpole" / "sac"
    run.mkdir(parents=True)
    (tmp_path / "runs" / "mdp_car" / "sac").mkdir(parents=True)  # another module's prefix
    (tmp_path / "runs" / "mdp_car_4x100000").mkdir()
    for name in ("metrics.csv", "config.json", "params.npz", "checkpoint.npz"):
        (run / name).write_text(name)
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "batch.json").write_text("{}")
    jobs = batch.parse_jobs("mdp_cartpole --runs sac")
    folders = batch.bundle(tmp_path / "b.tgz", jobs, logs)
    assert sorted(folders) == sorted([str(logs), "runs/mdp_cartpole"])
    with tarfile.open(tmp_path / "b.tgz") as tar:
        names = tar.getnames()
    assert "runs/mdp_cartpole/sac/metrics.csv" in names
    assert not [n for n in names if n.endswith(".npz")]
    (car,) = batch.parse_jobs("mdp_car --seeds 0-3")
    assert car.run_dirs() == [Path("runs/mdp_car"), Path("runs/mdp_car_4x100000")]


def test_a_job_without_time_is_skipped_and_a_failing_job_is_recorded(tmp_path):
    jobs = tmp_path / "jobs.txt"
    missing = tmp_path / "no_such_run"
    jobs.write_text(f"train {tmp_path / 'r'} --algo lac --env cartpole-cost\ncertify {missing}\n")
    logs = tmp_path / "logs"
    argv = [str(jobs), "--time-limit", "30", "--min-seconds", "60", "--logs", str(logs)]
    assert batch.main(argv) == 1  # the certify job fails: no such run directory
    record = json.loads((logs / "batch.json").read_text())
    skipped, certify = record["jobs"]
    assert skipped == {"line": 1, "skipped": "too little time left"}
    assert not (tmp_path / "r").exists()
    assert certify["rc"] == 2 and "lyajax certify" in certify["command"]
    assert "no_such_run" in open(certify["log"]).read()  # the job's own error message


def test_bad_budget_options_are_refused(tmp_path, capsys):
    jobs = tmp_path / "jobs.txt"
    jobs.write_text("mdp_cartpole\n")
    with pytest.raises(SystemExit):
        batch.main([str(jobs), "--time-limit", "0"])
    assert "--time-limit must be > 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        batch.main([str(tmp_path / "none.txt"), "--time-limit", "10"])
    assert "none.txt" in capsys.readouterr().err


def test_the_bundle_holds_the_results_files_the_batch_wrote(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    results = tmp_path / "experiments" / "results"
    results.mkdir(parents=True)
    old, new = results / "mdp_cartpole.json", results / "crm_cost.json"
    old.write_text("{}")
    os.utime(old, (1_000_000, 1_000_000))  # written before the batch began
    new.write_text("{}")
    (results / "crm_cost.npz").write_text("weights")
    logs = tmp_path / "logs"
    logs.mkdir()
    since = time.time() - 60
    held = batch.bundle(tmp_path / "b.tgz", batch.parse_jobs("run crm_cost"), logs, since)
    assert held == [str(logs), "experiments/results/crm_cost.json"]
    with tarfile.open(tmp_path / "b.tgz") as tar:
        assert "experiments/results/crm_cost.json" in tar.getnames()
        assert "experiments/results/mdp_cartpole.json" not in tar.getnames()


def run_fake_batch(tmp_path, monkeypatch, text: str, code: str, *options: str):
    """``batch.main`` on a jobs file ``text`` whose every job runs ``python -c code``: its
    exit status and ``batch.json``."""
    jobs = tmp_path / "jobs.txt"
    jobs.write_text(text)
    fake = [sys.executable, "-c", code]
    monkeypatch.setattr(batch.Job, "command", lambda self, limit: fake)
    logs = tmp_path / "logs"
    rc = batch.main([str(jobs), *options, "--logs", str(logs)])
    return rc, json.loads((logs / "batch.json").read_text())


def test_a_run_job_past_its_share_of_the_budget_is_stopped(tmp_path, monkeypatch):
    sleep = "import time; time.sleep(120)"
    options = ("--time-limit", "4", "--reserve", "1", "--min-seconds", "1")
    t0 = time.monotonic()
    rc, record = run_fake_batch(tmp_path, monkeypatch, "run crm_cost --quick\n", sleep, *options)
    assert rc == 1  # stopped: not a clean finish
    assert time.monotonic() - t0 < 60
    (entry,) = record["jobs"]
    assert entry["stopped"] == "time limit" and entry["rc"] != 0
    assert 2 <= entry["wall_s"] < 60


def test_gpus_give_every_training_job_a_card_of_its_own(tmp_path, monkeypatch):
    jobs = tmp_path / "jobs.txt"
    jobs.write_text("train a\ntrain b\ntrain c\n")
    show = "import os, time; print('card', os.environ['CUDA_VISIBLE_DEVICES']); time.sleep(1.5)"
    monkeypatch.setattr(batch.Job, "command", lambda self, limit: [sys.executable, "-c", show])
    logs = tmp_path / "logs"
    argv = [
        str(jobs),
        "--time-limit",
        "120",
        "--reserve",
        "0",
        "--gpus",
        "3,5",
        "--logs",
        str(logs),
    ]
    assert batch.main(argv) == 0
    record = json.loads((logs / "batch.json").read_text())
    assert record["parallel"] == 2 and record["gpus"] == ["3", "5"]
    by_line = {e["line"]: e for e in record["jobs"]}
    assert {by_line[1]["gpu"], by_line[2]["gpu"]} == {"3", "5"}  # the first two at once
    assert by_line[3]["gpu"] in ("3", "5") and by_line[3]["start_s"] >= 1.0  # a freed card
    for e in record["jobs"]:
        assert open(e["log"]).read().strip() == f"card {e['gpu']}"


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--gpus", "0-x"], "not a list of card numbers"),
        (["--gpus", "1,1"], "distinct card numbers"),
        (["--gpus", "0,1", "--parallel", "3"], "--parallel 3 is more than the 2 card(s)"),
    ],
)
def test_bad_gpu_lists_are_refused(tmp_path, capsys, extra, words):
    jobs = tmp_path / "jobs.txt"
    jobs.write_text("mdp_cartpole\n")
    with pytest.raises(SystemExit):
        batch.main([str(jobs), "--time-limit", "10", *extra])
    assert words in capsys.readouterr().err


def test_a_dry_run_prints_the_commands_in_order_and_runs_nothing(tmp_path, capsys):
    jobs = tmp_path / "jobs.txt"
    out = tmp_path / "r"
    jobs.write_text(f"report mdp_cartpole\nmdp_cartpole --runs sac\ntrain {out} --algo lac\n")
    logs = tmp_path / "logs"
    argv = [str(jobs), "--time-limit", "500", "--reserve", "100", "--logs", str(logs)]
    assert batch.main([*argv, "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[1:3] for ln in lines] == [["2", "module"], ["3", "train"], ["1", "report"]]
    assert lines[0].endswith("--runs sac --time-limit 400")
    assert not out.exists() and not logs.exists()


def test_a_needs_prefix_is_parsed_and_refused_where_it_means_nothing():
    first, second = batch.parse_jobs("~700 ablation_constraint --runs lsac\nrun crm_cost\n")
    assert (first.needs, first.name, first.args) == (
        700.0,
        "ablation_constraint",
        ("--runs", "lsac"),
    )
    assert second.needs is None
    for text, words in [
        ("~x mdp_cartpole", "'~x' is not a positive number of seconds"),
        ("~0 mdp_cartpole", "'~0' is not a positive number"),
        ("~60", "'~S' goes before a training job"),
        ("~60 report mdp_cartpole", "'~S' goes before a training job"),
    ]:
        with pytest.raises(ValueError, match=words):
            batch.parse_jobs(text)


def test_a_job_that_cannot_finish_is_skipped_and_the_next_gets_its_turn(tmp_path, monkeypatch):
    text = "~500 train a\n~2 train b\ntrain c\n"
    options = ("--time-limit", "120", "--reserve", "0", "--min-seconds", "1")
    rc, record = run_fake_batch(tmp_path, monkeypatch, text, "pass", *options)
    assert rc == 0
    skipped, b, c = record["jobs"]
    assert skipped["line"] == 1 and skipped["skipped"].startswith("needs ~500 s, ")
    assert (b["line"], b["rc"], c["line"], c["rc"]) == (2, 0, 3, 0)
    assert record["finished"] is True


def test_the_plan_replays_the_runners_rules_on_the_estimates():
    jobs = batch.parse_jobs("~720 train a\n~650 train b\n~560 train c\n~560 train d\ntrain e\n")

    def plan(time_limit, reserve):
        args = batch.parser().parse_args(
            ["x", "--time-limit", str(time_limit), "--reserve", str(reserve), "--parallel", "2"]
        )
        return batch.plan(jobs, args)

    # two slots: c takes b's slot at 650 s, d takes a's at 720 s, e (no estimate) c's at 1210 s
    assert plan(1430, 60) == {1: 0.0, 2: 0.0, 3: 650.0, 4: 720.0, 5: 1210.0}
    # a larger reserve: c and d no longer fit when a slot frees (1320 - 650 - 150 = 520 s)
    late = plan(1320, 150)
    assert late[3] == late[4] == "skipped (needs ~560 s, 520 s left)"
    assert late[5] == 650.0  # e runs to its time limit from the first free slot
    assert plan(100, 60) == {k: "skipped (too little time left)" for k in range(1, 6)}
