"""Bad input a user can type: exit status 2, a message naming the field, nothing written.

Every case runs the real ``lyajax`` entry point (``cli.main``) with real algorithms and
environments. ``train_run`` is replaced by a function that fails the test, so a case
that is not refused can never start training; a snapshot of the temporary directory
before and after proves that nothing was written.
"""

from __future__ import annotations

import json
import os

import pytest

from lyajax import cli, runs, train_command

NEW = ["train", "--algo", "sac", "--env", "cartpole-cost", "--no-progress"]
LAC = ["train", "--algo", "lac", "--env", "cartpole-cost", "--no-progress"]

# (argv after the command, text the error must contain). "{out}" is the run directory
# to create (under a fresh temporary directory); "{file}" is an existing regular file;
# "{dir}" an existing non-empty directory; "{run}" a run directory with a config.json.
CASES = [
    # names
    (["train", "--algo", "nope", "--env", "cartpole-cost", "--out", "{out}"],
     "unknown algorithm 'nope'"),
    (["train", "--algo", "sac", "--env", "nope", "--out", "{out}"], "unknown environment 'nope'"),
    (["train", "--algo", "sac", "--env", "cartpole-cots", "--out", "{out}"],
     "did you mean cartpole-cost"),
    (["train", "--algo", "sac"], "needs --env (or --resume RUN_DIR)"),
    (["train", "--env", "cartpole-cost", "--out", "{out}"], "needs --algo"),
    # seeds
    (NEW + ["--out", "{out}", "--seeds", "3-1"], "--seeds = '3-1'"),
    (NEW + ["--out", "{out}", "--seeds", "a"], "--seeds = 'a'"),
    (NEW + ["--out", "{out}", "--seeds", "1,1"], "distinct"),
    (NEW + ["--out", "{out}", "--seeds=-1"], "--seeds = '-1'"),
    (NEW + ["--out", "{out}", "--seeds", "4294967296"], "seed 4294967296 is outside the allowed"),
    # budget and loop options
    (NEW + ["--out", "{out}", "--steps", "2147483648"], "--steps = 2147483648 is outside"),
    (NEW + ["--out", "{out}", "--steps", "0"], "--steps = 0 is outside the allowed range [1,"),
    (NEW + ["--out", "{out}", "--steps=-5"], "--steps = -5"),
    (NEW + ["--out", "{out}", "--steps", "50"], "total_steps = 50"),
    (NEW + ["--out", "{out}", "--steps", "abc"], "--steps: invalid int value"),
    (NEW + ["--out", "{out}", "--chunk-evals", "0"], "--chunk-evals = 0"),
    (NEW + ["--out", "{out}", "--max-chunks", "0"], "--max-chunks = 0 is outside"),
    (NEW + ["--out", "{out}", "--max-chunks=-3"], "--max-chunks = -3"),
    (NEW + ["--out", "{out}", "--max-chunks", "x"], "--max-chunks: invalid int value"),
    (NEW + ["--out", "{out}", "--checkpoint-secs=-1"], "--checkpoint-secs = -1.0 is outside"),
    (NEW + ["--out", "{out}", "--checkpoint-secs", "nan"], "--checkpoint-secs = nan"),
    (NEW + ["--out", "{out}", "--time-limit", "0"], "--time-limit = 0.0 is outside the allowed"),
    (NEW + ["--out", "{out}", "--time-limit", "inf"], "--time-limit = inf"),
    (NEW + ["--out", "{out}", "--devices", "abc"], "devices = 'abc'"),
    (NEW + ["--out", "{out}", "--devices", "0"], "devices = 0"),
    (NEW + ["--out", "{out}", "--devices", "64"], "64"),
    # config fields
    (NEW + ["--out", "{out}", "--set", "bogus=1"], "unknown config field 'bogus'"),
    (NEW + ["--out", "{out}", "--set", "batch_sise=64"], "did you mean train.batch_size or"),
    (NEW + ["--out", "{out}", "--set", "agent.batch_size=64"], "'batch_size' in section agent"),
    (NEW + ["--out", "{out}", "--set", "trian.batch_size=64"], "unknown section 'trian'"),
    (NEW + ["--out", "{out}", "--set", "batch_size"], "expected field=value"),
    (NEW + ["--out", "{out}", "--set", "batch_size=abc"], "train.batch_size: cannot parse 'abc'"),
    (NEW + ["--out", "{out}", "--set", "batch_size=1.5"], "train.batch_size: cannot parse '1.5'"),
    (NEW + ["--out", "{out}", "--set", "batch_size=3e9"], "train.batch_size = 3e9 is outside"),
    (NEW + ["--out", "{out}", "--set", "batch_size=-1"], "OffPolicyConfig.batch_size = -1"),
    (NEW + ["--out", "{out}", "--set", "eval_episodes=0"], "eval_episodes = 0"),
    (NEW + ["--out", "{out}", "--set", "gamma=1.5"], "sac.Config.gamma = 1.5"),
    (NEW + ["--out", "{out}", "--set", "hidden=abc"], "agent.hidden: cannot parse 'abc'"),
    (NEW + ["--out", "{out}", "--set", "hidden=0,4"], "sac.Config.hidden = (0, 4)"),
    (LAC + ["--out", "{out}", "--set", "gamma=1.5"], "lac.Config.gamma = 1.5"),
    # env parameters
    (NEW + ["--out", "{out}", "--set", "env.gravity=nan"], "gravity = nan is not finite"),
    (NEW + ["--out", "{out}", "--set", "env.length=inf"], "length = inf is not finite"),
    (NEW + ["--out", "{out}", "--set", "env.gravity=-9.8"], "gravity = -9.8 is outside"),
    (NEW + ["--out", "{out}", "--set", "env.masscart=0"], "masscart = 0 is outside the allowed"),
    (NEW + ["--out", "{out}", "--set", "env.masspole=-1"], "masspole = -1"),
    (NEW + ["--out", "{out}", "--set", "env.tau=0"], "tau = 0 is outside the allowed range (0,"),
    (NEW + ["--out", "{out}", "--set", "env.max_steps=2.7"], "max_steps = 2.7 must be an integer"),
    (NEW + ["--out", "{out}", "--set", "env.max_steps=0"], "max_steps = 0"),
    (NEW + ["--out", "{out}", "--set", "env.gravity=abc"], "gravity = 'abc' is not a number"),
    (NEW + ["--out", "{out}", "--set", "env.disturbance=1,2"], "disturbance = [1.0, 2.0] has"),
    (NEW + ["--out", "{out}", "--set", "env.gravty=9"], "did you mean 'gravity'?"),
    (["train", "--algo", "sac", "--env", "quadrotor-cost", "--out", "{out}", "--set",
      "env.inertia=1,2"], "inertia = [1.0, 2.0] has shape (2,); the field has shape (3,)"),
    (["train", "--algo", "sac", "--env", "car", "--out", "{out}", "--set", "env.dt=-0.1"],
     "dt = -0.1 is outside"),
    # the run directory
    (NEW + ["--out", "{file}"], "exists and is not a directory"),
    (NEW + ["--out", "{file}/sub/run"], "is a file, not a directory"),
    (NEW + ["--out", "{dir}"], "exists and is not empty"),
    (NEW + ["--out", "{out}", "--compile-cache", "{file}/cache"], "compile cache"),
    # resume
    (["train", "--resume", "{run}", "--algo", "sac"], "--resume takes its settings"),
    (["train", "--resume", "{run}", "--set", "gamma=0.9"], "--resume takes its settings"),
    (["train", "--resume", "{out}"], "config.json not found"),
    (["train", "--resume", "{dir}"], "config.json not found"),
    # plot
    (["plot", "{out}"], "metrics.csv not found"),
    (["plot", "{dir}", "--out", "{file}/x.png"], "file is not a writable directory"),
]  # fmt: skip


def _snapshot(root):
    return sorted(
        (str(p.relative_to(root)), p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*")
    )


@pytest.fixture
def no_training(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("bad input reached train_run")

    monkeypatch.setattr(train_command, "train_run", refuse)


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(c[0][1:])[-60:] for c in CASES])
def test_bad_input_is_refused(no_training, tmp_path, capsys, argv, message):
    (tmp_path / "file").write_text("a regular file")
    (tmp_path / "dir").mkdir()
    (tmp_path / "dir" / "notes.txt").write_text("mine")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / runs.CONFIG).write_text("{}")
    subs = {"{out}": tmp_path / "new" / "run", "{file}": tmp_path / "file",
            "{dir}": tmp_path / "dir", "{run}": tmp_path / "run"}  # fmt: skip
    argv = [_sub(a, subs) for a in argv]
    before = _snapshot(tmp_path)
    try:
        rc = cli.main(argv)
    except SystemExit as e:  # argparse: a value of the wrong type
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err, err
    assert "Traceback" not in err
    assert _snapshot(tmp_path) == before  # nothing written, not even a directory


def _sub(arg: str, subs: dict) -> str:
    for k, v in subs.items():
        arg = arg.replace(k, str(v))
    return arg


def test_table_is_large():
    assert len(CASES) >= 40


def test_unwritable_out_is_refused(no_training, tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    if os.geteuid() == 0:  # root writes anywhere: let os.access answer as for a user
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, m: real(p, m) and str(p) != str(locked))
    try:
        rc = cli.main(NEW + ["--out", str(locked / "run")])
        assert rc == 2
        assert f"directory {locked} is not writable" in capsys.readouterr().err
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda r: r.pop("fingerprint"), "lacks 'fingerprint'"),
        (lambda r: r.pop("seeds"), "lacks 'seeds'"),
        (lambda r: r.update(seeds=[0, 2**32]), "cannot be rebuilt: --seeds"),
        (lambda r: r.update(sets=["bogus=1"]), "cannot be rebuilt: --set bogus"),
        (lambda r: r.update(env="nope"), "cannot be rebuilt: unknown environment"),
    ],
)
def test_resume_refuses_broken_config(no_training, tmp_path, capsys, edit, message):
    run = tmp_path / "run"
    run.mkdir()
    record = cli.config_record(cli.build("sac", "cartpole-cost"), [0, 1], 1)
    edit(record)
    (run / runs.CONFIG).write_text(json.dumps(record))
    before = _snapshot(tmp_path)
    assert cli.main(["train", "--resume", str(run)]) == 2
    err = capsys.readouterr().err
    assert message in err and str(run / runs.CONFIG) in err, err
    assert _snapshot(tmp_path) == before


def test_env_override_messages_name_the_field():
    import envs_jax

    cases = {
        "gravity": (float("nan"), "gravity = nan is not finite"),
        "masscart": (0.0, "masscart = 0.0 is outside the allowed range (0, inf)"),
        "disturbance": ([1.0], "disturbance = [1.0] has shape (1,); the field has shape ()"),
        "max_steps": (2.7, "max_steps = 2.7 must be an integer in the allowed range [1,"),
    }
    for field, (value, message) in cases.items():
        with pytest.raises(ValueError) as err:
            envs_jax.make("cartpole-cost", **{field: value})
        assert message in str(err.value)
    env, params = envs_jax.make("cartpole-cost", max_steps=200.0, gravity=3)
    assert env.max_steps == 200 and float(params.gravity) == 3.0


def test_help_has_no_internal_references(capsys):
    for argv in (["--help"], ["train", "--help"], ["plot", "--help"], ["list", "--help"]):
        with pytest.raises(SystemExit):
            cli.main(argv)
        text = capsys.readouterr().out
        assert text.strip()
        for ref in ("§", "issue", "DESIGN", "``"):
            assert ref not in text, (argv, ref)


def test_run_too_large_for_the_device_is_refused(no_training, tmp_path, capsys, monkeypatch):
    from lyajax import memory

    monkeypatch.setattr(memory, "device_limit", lambda: 2**20)
    out = tmp_path / "run"
    assert cli.main(NEW + ["--out", str(out), "--seeds", "0-3"]) == 2
    err = capsys.readouterr().err
    assert "memory: trainer state" in err and "for 4 seed(s)" in err and ".buffer" in err
    assert "the device can allocate 1.0 MiB" in err and "--set buffer_size=N" in err
    assert not out.exists()
