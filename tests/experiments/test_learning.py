"""The learning-curve experiment modules: every run builds, and one runs end to end (--quick)."""

from __future__ import annotations

import importlib
import json

import pytest

from experiments import learning
from experiments.budgets import QUICK_REASON
from lyajax import algos, cli
from lyajax.overrides import parse_sets, replace_fields

CLASSIC = (
    "mdp_cartpole",
    "mdp_quadrotor",
    "mdp_car",
    "cmdp_cartpole",
    "cmdp_point_circle",
    "cmdp_quadrotor",
    "ablation_constraint",
    "ablation_alpha3",
    "ablation_lyapunov",
)
MJX = ("mdp_fetch", "cmdp_ant", "cmdp_halfcheetah", "cpo_ant", "cpo_halfcheetah", "parallel_envs")
MODULES = CLASSIC + MJX  # the MJX modules build in a heavy test; their items are parsed in CI


@pytest.mark.parametrize(
    "name",
    [
        m
        if m not in MJX
        else pytest.param(m, marks=pytest.mark.heavy)  # MJX trainers: ~1.5 min per module on CI
        for m in MODULES
    ],
)
def test_every_run_builds_at_full_and_quick_size(name):
    exp = importlib.import_module(f"experiments.{name}").EXPERIMENT
    assert exp.name == name and exp.claim and exp.runs
    for run in exp.runs.values():
        algo, env, sets, steps, sweep = learning.unpack(run)
        if sweep:  # validates every --set and --sweep item, at every grid point
            (full,) = cli.build_sweep(algo, env, list(sets), steps, sweep)
            (quick,) = cli.build_sweep(
                algo, env, list(learning.with_quick(algo, env, sets)), 1024, sweep
            )
        else:
            full = cli.build(algo, env, list(sets), steps)  # validates every --set item
            quick = cli.build(algo, env, list(learning.with_quick(algo, env, sets)), 1024)
        assert full.trainer.num_evals >= quick.trainer.num_evals >= 1


def test_quick_run_writes_curves_and_plot(tmp_path):
    exp = importlib.import_module("experiments.cmdp_point_circle").EXPERIMENT
    argv = ["--quick", "--runs", "ppo", "--root", str(tmp_path / "r"), "--results", str(tmp_path)]
    assert learning.main(exp, argv) == 0
    data = json.loads((tmp_path / "cmdp_point_circle_quick.json").read_text())
    run = data["runs"]["ppo"]
    assert run["finished"] and run["seeds"] == [0, 1] and data["claim"] == exp.claim
    assert run["num_envs"] == 1  # the classic on-policy loop: one env per seed
    c = run["curves"]
    assert c["env_steps"] == [512, 1024]
    for m in exp.metrics:
        assert len(c[m]["mean"]) == 2 and len(c[m]["final_per_seed"]) == 2
        assert c[m]["max_last_fifth"] >= min(c[m]["mean"])
    assert (tmp_path / "cmdp_point_circle_quick.png").stat().st_size > 10_000
    t = run["training_s"]  # from the run's timing.json: one training invocation
    assert t["invocations"] == 1 and t["run_s"] > 0 and t["compile_s"] > 0, t
    thesis = algos.loop_config("ppo", "point-circle").total_steps
    assert run["budget"] == {"steps": 1024, "thesis_steps": thesis, "reason": QUICK_REASON}
    md = (tmp_path / "cmdp_point_circle_quick.md").read_text()
    assert f"| ppo | ppo | point-circle | 2 | 1024 / 1024 (thesis {thesis}) |" in md
    # the plot has a line per run in every panel whose metric the run logged
    other = json.loads(json.dumps(run))
    del other["curves"][exp.metrics[-1]]
    data["runs"]["lppo"] = other
    drawn = learning.plot(exp, data, tmp_path / "two.png")
    assert drawn[exp.metrics[0]] == ["ppo", "lppo"] and drawn[exp.metrics[-1]] == ["ppo"]


def test_quick_keeps_a_runs_own_env_count():
    from experiments.parallel_envs import SINGLE_ENV

    single = learning.with_quick("ppo", "halfcheetah-safe", SINGLE_ENV)
    default = learning.with_quick("ppo", "halfcheetah-safe", ())
    assert [s for s in single if s.startswith("num_envs=")] == ["num_envs=1"]
    assert default[-1] == "num_envs=2"  # the quick MJX loop: two envs per seed
    assert single[-1] != "num_envs=2" and "unroll_length=256" in single  # quick still shrinks


def test_unknown_run_label_is_refused(capsys):
    exp = importlib.import_module("experiments.mdp_cartpole").EXPERIMENT
    with pytest.raises(SystemExit):
        learning.main(exp, ["--runs", "lac-valu"])
    assert "unknown runs ['lac-valu']" in capsys.readouterr().err


@pytest.mark.parametrize("name", MJX)
def test_mjx_modules_items_parse(name):
    """Every --set / --sweep item of the MJX modules names a real field with a valid value
    (the config sections only: no MuJoCo model is loaded)."""
    exp = importlib.import_module(f"experiments.{name}").EXPERIMENT
    for run in exp.runs.values():
        algo, env, sets, steps, sweep = learning.unpack(run)
        mod = algos.module(algo)
        configs = cli.default_configs(algo, mod, env)
        items = list(learning.with_quick(algo, env, sets))
        items += [
            f"{f.partition('=')[0]}={v}" for f in sweep for v in f.partition("=")[2].split(",")
        ][:1]
        changes, env_overrides = parse_sets(items, configs)
        for section, fields in changes.items():
            replace_fields(configs[section], fields)  # validates the values


@pytest.mark.parametrize("name", MODULES)
def test_a_shared_run_is_declared_as_the_run_it_shares(name):
    exp = importlib.import_module(f"experiments.{name}").EXPERIMENT
    for label, target in exp.shared.items():
        module, other = target.split("/")
        owner = importlib.import_module(f"experiments.{module}").EXPERIMENT
        assert exp.runs[label] == owner.runs[other], (label, target)


def test_shared_runs_train_and_report_from_the_owning_modules_folder(tmp_path, monkeypatch):
    exp = importlib.import_module("experiments.ablation_lyapunov").EXPERIMENT
    assert exp.shared["value"] == "mdp_cartpole/lac-value"
    sized = tmp_path / "ablation_lyapunov_4x100000"
    assert (
        learning.run_dir_of(exp, sized, "value") == tmp_path / "mdp_cartpole_4x100000" / "lac-value"
    )
    assert learning.run_dir_of(exp, sized, "horizon-5") == sized / "horizon-5"
    own = tmp_path / "elsewhere"  # a --root not named after the experiment keeps every run
    assert learning.run_dir_of(exp, own, "value") == own / "value"
    trained = []

    def fake_train(run_dir, *args):
        trained.append(run_dir)
        return 0  # "finished before": nothing new

    monkeypatch.setattr(learning.harness, "train", fake_train)
    root = tmp_path / "ablation_lyapunov"
    args = learning.learning_args.parse(exp, ["--runs", "value,horizon-5"])
    assert learning.train_all(exp, args, root) == {}
    assert trained == [tmp_path / "mdp_cartpole" / "lac-value", root / "horizon-5"]
