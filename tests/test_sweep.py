"""``lyajax train --sweep``: grids as one vmapped program, static fields as groups."""

from __future__ import annotations

import json

import numpy as np
import pytest

import envs_jax
from lyajax import cli, runs, sweep
from tests.cli_process import CliProcess, cli_main_in_subprocess

TINY = [
    "eval_every=500",
    "eval_episodes=2",
    "warmup_steps=200",
    "grad_steps_per_iter=2",
    "batch_size=16",
    "actor_hidden=(16,16)",
    "lyapunov_hidden=(16,16)",
]


def _argv(out, *extra, seeds="0"):
    argv = ["train", "--algo", "lac", "--env", "cartpole-cost", "--steps", "1000"]
    argv += ["--seeds", seeds, "--out", str(out), "--no-progress"]
    argv += [x for s in TINY for x in ("--set", s)]
    return [*argv, *extra]


def _train(out, *extra, seeds="0"):
    return cli.main(_argv(out, *extra, seeds=seeds))


def test_parse_and_classify():
    grid = sweep.parse_sweep(["alpha3=0.5,1", "actor_hidden=(8,8),(16,16)", "env.gravity=9.8"])
    assert grid.fields == ("alpha3", "actor_hidden", "env.gravity")
    assert grid.values[1] == ("(8,8)", "(16,16)")
    assert len(grid.points()) == 4
    assert grid.labels()[0] == "alpha3=0.5 actor_hidden=(8,8) env.gravity=9.8"
    built = cli.build("lac", "cartpole-cost")
    _, env_params = envs_jax.make("cartpole-cost")
    hp = type(sweep.hparams_of(built.configs["agent"], 1))._fields
    kinds = sweep.classify(grid, built.configs, env_params._fields, hp)
    assert kinds == {"alpha3": "traced", "actor_hidden": "static", "env.gravity": "traced"}
    groups = sweep.groups(grid, kinds)
    assert [g["static"] for g in groups] == [("actor_hidden=(8,8)",), ("actor_hidden=(16,16)",)]
    assert [i for i, _ in groups[1]["points"]] == [1, 3]
    for bad, msg in [
        (["alpha3"], "expected FIELD=v1,v2"),
        (["alpha3=0.5,"], "empty value"),
        (["alpha3=1,1"], "listed twice"),
        (["alpha3=1", "alpha3=2"], "swept twice"),
    ]:
        with pytest.raises(ValueError, match=msg):
            sweep.parse_sweep(bad)


@pytest.mark.parametrize(
    "extra, msg",
    [
        (["--sweep", "alpha=0.5,1"], "did you mean"),
        (["--sweep", "alpha3=0.5", "--set", "alpha3=1"], "also given with --set"),
        (["--sweep", "env.gravity=9.8,-1"], "--sweep point"),
    ],
)
def test_bad_sweeps_are_refused_before_anything_is_written(tmp_path, capsys, extra, msg):
    assert _train(tmp_path / "r", *extra) == 2
    assert msg in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_grid_equals_single_point_runs_bit_for_bit(tmp_path):
    """A 2 x 3 grid (agent hparam x env param) in one program: every point's rows equal the
    run of that point alone, bit for bit. Both are vmapped 6 wide (the single-point runs
    over seeds 0-5, compared on seed 0): XLA's CPU kernels change the last bits with the
    vmapped width, not with the other members' values. The seven runs are ``cli.main``
    calls in one fresh process (``tests.cli_process.cli_main_in_subprocess``: XLA:CPU's LLVM
    at -O0 for all of them, so their two programs compile in about half the time)."""
    grid = ["--sweep", "alpha3=0.5,1.0", "--sweep", "env.gravity=9.8,10,11"]
    cache = ["--compile-cache", str(tmp_path / "cache")]  # the six singles: one program
    points = [(a, g) for a in ("0.5", "1.0") for g in ("9.8", "10", "11")]
    argvs = [_argv(tmp_path / "grid", *grid)] + [
        _argv(tmp_path / f"s{k}", "--sweep", f"alpha3={a}", "--sweep", f"env.gravity={g}",
              *cache, seeds="0-5")
        for k, (a, g) in enumerate(points)
    ]  # fmt: skip
    assert cli_main_in_subprocess(argvs) == [0] * (1 + len(points))
    table = runs.read_metrics(tmp_path / "grid" / runs.METRICS)
    record = runs.read_config(tmp_path / "grid")
    assert record["sweep"]["kinds"] == {"alpha3": "traced", "env.gravity": "traced"}
    assert len(record["sweep"]["labels"]) == 6 and "group-0" not in {
        p.name for p in (tmp_path / "grid").iterdir()
    }
    assert sorted(set(table["sweep"].astype(int))) == list(range(6))
    for k in range(len(points)):
        single = runs.read_metrics(tmp_path / f"s{k}" / runs.METRICS)
        rows, mine = table["sweep"] == k, single["seed"] == 0
        names = [n for n in single if n not in ("seed", "env_steps", "sweep")]
        for n in ["env_steps", *names]:
            np.testing.assert_array_equal(table[n][rows], single[n][mine], err_msg=n)
    # the points differ from each other (the values reached the members)
    last = table["env_steps"] == table["env_steps"].max()
    assert len(set(np.round(table["train/alpha3"][last], 6))) == 2
    assert len(set(table["eval/cost"][last])) == 3  # gravity changes the dynamics


def test_static_field_runs_groups_and_merges_resumably(tmp_path):
    """Two static groups of two traced points: stop inside group 0, resume, merge. The
    ``cli.main`` calls run in one fresh process (``tests.cli_process.CliProcess``: XLA:CPU's LLVM
    at -O0, so the two groups' programs compile in about half the time; the resume reuses
    group 0's program as it would here)."""
    out = tmp_path / "r"
    items = ["--sweep", "lyapunov=value,cost", "--sweep", "alpha3=0.5,0.8"]
    resume = ["train", "--resume", str(out), "--no-progress"]
    with CliProcess() as proc:
        assert proc.main(_argv(out, *items, "--max-chunks", "1")) == 0  # stops inside group 0
        assert (out / "group-0" / runs.CHECKPOINT).is_file()
        assert not (out / "group-1" / runs.METRICS).exists()
        assert proc.main(resume) == 0
        parent = json.loads((out / runs.CONFIG).read_text())
        assert parent["groups"] == 2 and parent["sweep"]["kinds"]["lyapunov"] == "static"
        table = runs.read_metrics(out / runs.METRICS)
        assert sorted(set(table["sweep"].astype(int))) == [0, 1, 2, 3]
        g1 = runs.read_metrics(out / "group-1" / runs.METRICS)
        assert sorted(set(g1["sweep"].astype(int))) == [2, 3]  # global grid indices
        for g in ("group-0", "group-1"):
            assert (out / g / runs.PARAMS).is_file()
        assert proc.main(resume) == 0  # finished: no-op


def test_one_program_sweep_resumes_to_the_uninterrupted_rows(tmp_path):
    """A sweep of traced values is one program in the run directory itself (no groups):
    stopped after one chunk, ``--resume`` continues it from the checkpoint and the finished
    rows equal those of the same sweep run without a stop, bit for bit."""
    items = ["--sweep", "env.gravity=9.8,11"]
    stopped = tmp_path / "stopped"
    with CliProcess() as proc:
        assert proc.main(_argv(tmp_path / "whole", *items)) == 0
        assert proc.main(_argv(stopped, *items, "--max-chunks", "1")) == 0
        assert (stopped / runs.CHECKPOINT).is_file() and not (stopped / "group-0").exists()
        assert proc.main(["train", "--resume", str(stopped), "--no-progress"]) == 0
    whole = runs.read_metrics(tmp_path / "whole" / runs.METRICS)
    resumed = runs.read_metrics(stopped / runs.METRICS)
    assert resumed["env_steps"].max() == 1000 and sorted(set(resumed["sweep"])) == [0, 1]
    for name in whole:
        np.testing.assert_array_equal(resumed[name], whole[name], err_msg=name)


def test_eval_refuses_a_swept_run_by_name(tmp_path):
    d = tmp_path / "r"
    d.mkdir()
    runs.write_json(d / runs.CONFIG, {"algo": "lac", "sweep": {"labels": ["a=1", "a=2"]}})
    from lyajax.evaluation.loading import load_run

    with pytest.raises(ValueError, match="--sweep run \\(2 grid points\\)"):
        load_run(d)
