"""The ``lyajax`` command line: parsing, bad input, run directories, resume, NaN stop.

Most tests drive a tiny fake algorithm through the real CLI code path (``build``,
``train_run``, ``metrics.csv``, checkpoints); ``test_real_*`` trains the real LAC/SAC
off-policy trainer for a few thousand steps.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import types
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax import registry
from lyajax import algos, builder, checkpoints, cli, overrides, runs
from lyajax.train.config import check_range
from lyajax.types import Trainer
from tests.cli_process import REPO, cli_main_in_subprocess, subprocess_env

# ----------------------------------------------------------------------------- a fake algorithm


@dataclasses.dataclass(frozen=True, kw_only=True)
class FakeLoopConfig:
    total_steps: int = 600
    eval_every: int = 100


@dataclasses.dataclass(frozen=True, kw_only=True)
class FakeConfig:
    lr: float = 0.1
    nan_seed: int = -1  # this seed's eval/cost becomes NaN at eval 3
    hidden: tuple = (4, 4)

    def __post_init__(self):
        check_range("FakeConfig", "lr", self.lr, 0.0, lo_open=True)


def _fake_make_train(env, env_params, agent, config):
    config = types.SimpleNamespace(**dataclasses.asdict(agent), **dataclasses.asdict(config))
    num_evals = config.total_steps // config.eval_every

    def init(key):
        seed = jax.random.key_data(key)[-1].astype(jnp.int32)
        return {"key": key, "seed": seed, "evals": jnp.int32(0), "agent": {"w": jnp.zeros(3)}}

    def body(c, _):
        key, sub = jax.random.split(c["key"])
        w = c["agent"]["w"] + config.lr * jax.random.normal(sub, (3,))
        evals = c["evals"] + 1
        cost = jnp.sum(w**2)
        cost = jnp.where((c["seed"] == config.nan_seed) & (evals == 3), jnp.nan, cost)
        new = {"key": key, "seed": c["seed"], "evals": evals, "agent": {"w": w}}
        return new, {"eval/cost": cost, "eval/return": -cost, "train/w0": w[0]}

    def run(carry, n):
        return jax.lax.scan(body, carry, None, length=n)

    return Trainer(init, run, lambda k: run(init(k), num_evals), num_evals, config.eval_every)


class _FakeParams(NamedTuple):
    mass: jax.Array = jnp.float32(1.0)


class _FakeEnv:
    obs_size, action_size, max_steps = 2, 1, 10

    def default_params(self):
        return _FakeParams()


FAKE = types.SimpleNamespace(
    FAMILY="fake",
    default_config=lambda env_name: FakeConfig(),
    make=lambda obs_size, action_size, config: config,
)


@pytest.fixture
def fake(monkeypatch):
    real_module, real_loop = algos.module, algos.loop_config
    monkeypatch.setattr(algos, "module", lambda n: FAKE if n == "fake" else real_module(n))
    monkeypatch.setattr(
        algos,
        "loop_config",
        lambda n, env, **kw: FakeLoopConfig() if n == "fake" else real_loop(n, env, **kw),
    )
    monkeypatch.setattr(builder, "_trainer_factory", lambda family: _fake_make_train)
    if "fake-env" not in registry._REGISTRY:
        registry.names()
        registry.register("fake-env", _FakeEnv)


def train(tmp_path, *extra, name="run"):
    out = tmp_path / name
    argv = ["train", "--algo", "fake", "--env", "fake-env", "--out", str(out), "--no-progress"]
    return cli.main(argv + list(extra)), out


# ----------------------------------------------------------------------------- tests


def test_list(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    assert "algorithms:" in out and "lac" in out and "environments:" in out
    for name in envs_jax.names():
        assert name in out


def test_python_m_lyajax_is_the_command():
    """``python -m lyajax`` (project on PYTHONPATH, no installed script) runs the same CLI,
    exit status included."""
    run = [sys.executable, "-m", "lyajax"]
    env = {**subprocess_env(), "PYTHONPATH": str(REPO)}
    listed = subprocess.run([*run, "list"], capture_output=True, text=True, env=env, check=False)
    assert listed.returncode == 0 and "cartpole-cost" in listed.stdout
    bad = subprocess.run(
        [*run, "train", "--algo", "no-such-algo", "--env", "cartpole-cost"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert bad.returncode == 2 and "no-such-algo" in bad.stderr


def test_train_writes_run_dir(fake, tmp_path):
    rc, out = train(tmp_path, "--seeds", "0-2", "--set", "lr=0.2", "--chunk-evals", "2")
    assert rc == 0
    cfg = json.loads((out / runs.CONFIG).read_text())
    assert cfg["algo"] == "fake" and cfg["seeds"] == [0, 1, 2]
    assert cfg["config"]["agent"]["lr"] == 0.2 and cfg["config"]["train"]["total_steps"] == 600
    assert cfg["chunk_evals"] == 2
    assert cfg["versions"]["jax"] == jax.__version__
    table = runs.read_metrics(out / runs.METRICS)
    assert list(table)[:4] == ["seed", "env_steps", "eval/cost", "eval/return"]
    assert len(table["seed"]) == 3 * 6
    np.testing.assert_array_equal(np.unique(table["env_steps"]), np.arange(1, 7) * 100)
    # the fake trainer has no batched matmuls, so here even the seed count does not matter;
    # what holds for real agents is in test_real_seed_depends_on_count_not_companions
    rc, alone = train(tmp_path, "--seeds", "1", "--set", "lr=0.2", name="alone")
    t1 = runs.read_metrics(alone / runs.METRICS)
    np.testing.assert_array_equal(t1["eval/cost"], table["eval/cost"][table["seed"] == 1])
    with np.load(out / runs.PARAMS) as z:
        assert z["['w']"].shape == (3, 3)
    assert (out / runs.CURVES).stat().st_size > 0


def test_resume_equals_uninterrupted(fake, tmp_path):
    assert train(tmp_path, "--seeds", "0,4", name="full")[0] == 0
    rc, part = train(tmp_path, "--seeds", "0,4", "--max-chunks", "2", "--checkpoint-secs", "0")
    assert rc == 0 and not (part / runs.PARAMS).exists()
    assert len(runs.read_metrics(part / runs.METRICS)["seed"]) == 4
    assert cli.main(["train", "--resume", str(part), "--no-progress"]) == 0
    a = runs.read_metrics(tmp_path / "full" / runs.METRICS)
    b = runs.read_metrics(part / runs.METRICS)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    with np.load(tmp_path / "full" / runs.PARAMS) as za, np.load(part / runs.PARAMS) as zb:
        np.testing.assert_array_equal(za["['w']"], zb["['w']"])


def test_resume_rewinds_rows_after_checkpoint(fake, tmp_path, capsys):
    train(tmp_path, "--seeds", "2", name="full")
    rc, part = train(tmp_path, "--seeds", "2", "--max-chunks", "1", "--checkpoint-secs", "0")
    first = (part / runs.CHECKPOINT).read_bytes()  # at eval 1
    resume = ["train", "--resume", str(part), "--no-progress"]
    assert cli.main(resume + ["--max-chunks", "2"]) == 0  # stops with a checkpoint at eval 3
    assert len(runs.read_metrics(part / runs.METRICS)["seed"]) == 3
    (part / runs.CHECKPOINT).write_bytes(first)  # as if killed -9 before the second save
    assert cli.main(resume) == 0  # rewinds to eval 1, recomputes evals 2-6
    a = runs.read_metrics(tmp_path / "full" / runs.METRICS)
    b = runs.read_metrics(part / runs.METRICS)
    np.testing.assert_array_equal(a["eval/cost"], b["eval/cost"])
    np.testing.assert_array_equal(a["env_steps"], b["env_steps"])


def test_max_chunks_always_checkpoints(fake, tmp_path, capsys):
    rc, part = train(tmp_path, "--max-chunks", "2", "--checkpoint-secs", "1e9")
    assert rc == 0 and (part / runs.CHECKPOINT).exists() and not (part / runs.PARAMS).exists()
    assert checkpoints.read_checkpoint_meta(part / runs.CHECKPOINT)["evals_done"] == 2
    assert (
        f"stopped early by --max-chunks; checkpoint written; resume with: lyajax train "
        f"--resume {part}" in capsys.readouterr().out
    )


def test_resume_without_checkpoint_starts_again(fake, tmp_path, capsys):
    """Killed before its first checkpoint: --resume trains from step 0 (same numbers)."""
    assert train(tmp_path, "--seeds", "1,2", name="full")[0] == 0
    rc, part = train(tmp_path, "--seeds", "1,2", "--max-chunks", "2")
    (part / runs.CHECKPOINT).unlink()
    assert cli.main(["train", "--resume", str(part), "--no-progress"]) == 0
    assert "no checkpoint yet; starting again from env step 0" in capsys.readouterr().err
    a = runs.read_metrics(tmp_path / "full" / runs.METRICS)
    b = runs.read_metrics(part / runs.METRICS)
    np.testing.assert_array_equal(a["eval/cost"], b["eval/cost"])


def test_corrupt_checkpoint(fake, tmp_path, capsys):
    rc, out = train(tmp_path, "--max-chunks", "1", "--checkpoint-secs", "0")
    (out / runs.CHECKPOINT).write_bytes(b"not a zip file")
    assert cli.main(["train", "--resume", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert str(out / runs.CHECKPOINT) in err and "corrupt" in err


def test_nan_stops_and_keeps_rows(fake, tmp_path, capsys):
    rc, out = train(tmp_path, "--seeds", "0-1", "--set", "nan_seed=1")
    assert rc == 1
    err = capsys.readouterr().err
    assert "eval/cost" in err and "seed 1" in err and "env step 300" in err
    table = runs.read_metrics(out / runs.METRICS)
    assert len(table["seed"]) == 2 * 3  # evals 1, 2 and the NaN one
    assert np.isfinite(table["eval/cost"][:4]).all()
    assert np.isnan(table["eval/cost"][(table["seed"] == 1) & (table["env_steps"] == 300)])
    assert (out / runs.CONFIG).exists() and not (out / runs.PARAMS).exists()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--algo", "nope", "--env", "fake-env"], "unknown algorithm 'nope'; known: cpo, ddpg"),
        (["--algo", "fake", "--env", "nope"], "unknown environment 'nope'; known:"),
        (["--algo", "fake", "--env", "fake-env", "--set", "bogus=1"], "unknown config field"),
        (["--algo", "fake", "--env", "fake-env", "--set", "lr=-1"], "FakeConfig.lr = -1.0"),
        (["--algo", "fake", "--env", "fake-env", "--set", "lr=abc"], "cannot parse 'abc'"),
        (["--algo", "fake", "--env", "fake-env", "--set", "lr"], "expected field=value"),
        (["--algo", "fake", "--env", "fake-env", "--seeds", "3-1"], "--seeds = '3-1'"),
        (["--algo", "fake", "--env", "fake-env", "--set", "env.nope=1"], "unknown override"),
        (["--algo", "fake", "--env", "fake-env", "--chunk-evals", "0"], "--chunk-evals = 0"),
        (["--algo", "fake"], "needs --env (or --resume RUN_DIR)"),
    ],
)
def test_bad_input(fake, tmp_path, capsys, extra, message):
    argv = ["train", "--no-progress"] + extra
    if "--env" in extra:
        argv += ["--out", str(tmp_path / "x")]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert not (tmp_path / "x").exists()  # nothing created before the input is valid


def test_train_without_out_names_its_run_directory(fake, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["train", "--no-progress", "--algo", "fake", "--env", "fake-env", "--steps", "300"]
    assert cli.main(argv) == 0 and cli.main(argv) == 0
    made = sorted(p.relative_to(tmp_path) for p in (tmp_path / "runs").iterdir())
    assert len(made) == 2 and all(p.name.startswith("fake-fake-env-") for p in made)
    err = capsys.readouterr().err
    assert all(f"run directory: {p} (no --out given)" in err for p in made)
    assert all((tmp_path / p / runs.METRICS).exists() for p in made)


@pytest.mark.parametrize("command", ["train", "plot", "eval", "certify"])
def test_unknown_option_is_reported_by_its_sub_command(command, capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(
            [command] + ([] if command == "train" else ["some_dir"]) + ["--no-such-option", "1"]
        )
    err = capsys.readouterr().err
    assert stop.value.code == 2 and f"usage: lyajax {command} " in err
    assert f"lyajax {command}: error: unrecognized arguments: --no-such-option 1" in err


def test_unknown_field_lists_fields(fake, tmp_path, capsys):
    train(tmp_path, "--set", "bogus=1")
    err = capsys.readouterr().err
    assert "agent.lr" in err and "train.total_steps" in err


def test_existing_out_is_not_overwritten(fake, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert train(tmp_path)[0] == 2
    assert "--resume" in capsys.readouterr().err and not (out / runs.CONFIG).exists()
    assert train(tmp_path, "--force")[0] == 0
    assert (out / "notes.txt").read_text() == "mine" and (out / runs.METRICS).exists()


def test_resume_rejects_other_settings(fake, tmp_path, capsys):
    rc, out = train(tmp_path)
    assert cli.main(["train", "--resume", str(out), "--algo", "fake"]) == 2
    assert "--resume takes its settings from config.json" in capsys.readouterr().err


def test_plot_command(fake, tmp_path):
    train(tmp_path, "--seeds", "0-1", name="a")
    train(tmp_path, "--seeds", "0-1", "--set", "lr=0.3", name="b")
    png = tmp_path / "overlay.png"
    rc = cli.main(["plot", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(png)])
    assert rc == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cli.main(["plot", str(tmp_path / "a"), "--metric", "eval/nope"]) == 2


def test_coerce_types():
    assert overrides.coerce(3, "1e3", "x") == 1000
    assert overrides.coerce(True, "false", "x") is False
    assert overrides.coerce((256, 256), "64,64,64", "x") == (64, 64, 64)
    assert overrides.coerce(0.5, "2", "x") == 2.0
    with pytest.raises(ValueError, match="cannot parse '1.5' as int"):
        overrides.coerce(3, "1.5", "x")


# ----------------------------------------------------------------------------- the real trainer

TINY = ["--set", "hidden=16,16", "--set", "eval_every=500", "--set", "warmup_steps=200",
        "--set", "eval_episodes=2", "--set", "grad_steps_per_iter=4", "--set", "batch_size=32",
        "--set", "env.max_steps=50"]  # fmt: skip


REAL_SAC = ["train", "--algo", "sac", "--env", "cartpole-cost", "--steps", "1500"]
REAL_SAC += ["--no-progress"] + TINY
#: The companions of seed 0 in ``test_real_seed_depends_on_count_not_companions``.
SEED_SETS = ("0,1", "1,0", "0,2")


#: The two tests reading ``real_sac`` run on one xdist worker (``--dist loadgroup``).
real_sac_group = pytest.mark.xdist_group("real_sac")


@pytest.fixture(scope="module")
def real_sac(tmp_path_factory):
    """``(root, exit codes)`` of the real SAC runs of the two tests below: uninterrupted,
    stopped after one chunk, resumed, then seed 0 beside three companions. One build request
    (seed lists do not enter it), so one compile serves all six ``cli.main`` calls; they run
    in one fresh process (``tests.cli_process.CliProcess``, XLA:CPU's LLVM at -O0) and both
    tests compare those runs with each other bit for bit."""
    root = tmp_path_factory.mktemp("real_sac")
    part = root / "part"
    stop = ["--max-chunks", "1", "--checkpoint-secs", "0"]
    argvs = [
        REAL_SAC + ["--seeds", "0-1", "--out", str(root / "full")],
        REAL_SAC + ["--seeds", "0-1", "--out", str(part), *stop],
        ["train", "--resume", str(part), "--no-progress"],
    ]
    argvs += [
        REAL_SAC + ["--seeds", s, "--out", str(root / s.replace(",", "_"))] for s in SEED_SETS
    ]
    return root, cli_main_in_subprocess(argvs)


@pytest.mark.slow
@real_sac_group
def test_real_train_resume_bit_identical(real_sac):
    """SAC on cartpole-cost, 2 seeds x 1500 steps: files, then stop+resume == uninterrupted."""
    root, rcs = real_sac
    assert rcs[:3] == [0, 0, 0]  # full run; stopped after one chunk; resumed
    full = root / "full"
    for name in runs.RUN_FILES:
        assert (full / name).stat().st_size > 0, name
    table = runs.read_metrics(full / runs.METRICS)
    for col in ("eval/cost", "eval/return", "eval/length", "train/critic_loss"):
        assert col in table and np.isfinite(table[col]).all(), col
    np.testing.assert_array_equal(table["env_steps"], [500, 500, 1000, 1000, 1500, 1500])
    part = root / "part"
    timing = runs.read_timing(part)  # one record per invocation: stopped, then finished
    assert [(t["evals_done"], t["finished"]) for t in timing] == [(1, False), (3, True)], timing
    a, b = runs.read_metrics(full / runs.METRICS), runs.read_metrics(part / runs.METRICS)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    with np.load(full / runs.PARAMS) as za, np.load(part / runs.PARAMS) as zb:
        assert za.files == zb.files and any("actor" in f for f in za.files)
        for f in za.files:
            np.testing.assert_array_equal(za[f], zb[f], err_msg=f)


@pytest.mark.slow
@real_sac_group
def test_real_seed_depends_on_count_not_companions(real_sac):
    """SAC: seed 0 of --seeds 0,1 == of --seeds 1,0 == of --seeds 0,2, bit for bit.

    (Alone or among 3 seeds the numbers differ in the last bits from the first evaluations
    on: the batch size changes XLA's matmul kernels; README "Command line".)
    """
    root, rcs = real_sac
    assert rcs[3:] == [0] * len(SEED_SETS)
    tables = {}
    for seeds in SEED_SETS:
        table = runs.read_metrics(root / seeds.replace(",", "_") / runs.METRICS)
        tables[seeds] = {k: v[table["seed"] == 0] for k, v in table.items()}
    assert np.isfinite(tables["0,1"]["train/critic_loss"]).all()
    for seeds in ("1,0", "0,2"):
        for k, v in tables["0,1"].items():
            np.testing.assert_array_equal(v, tables[seeds][k], err_msg=f"{seeds} {k}")


def test_train_rejects_more_devices_than_exist(tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli.main(
        ["train", "--algo", "sac", "--env", "cartpole-cost", "--out", str(out), "--devices", "64"]
    )
    assert rc == 2
    assert "64" in capsys.readouterr().err
    assert not out.exists()  # nothing written


@pytest.mark.slow
def test_compile_cache_is_reused_across_processes(tmp_path, capsys):
    """``--compile-cache DIR``: the first process writes its compiled program to DIR, a second
    identical run (a new process) gets the same metrics; a path that cannot be a directory
    is rejected before anything is built."""
    cache = tmp_path / "xla"
    cmd = [sys.executable, "-m", "lyajax.cli", "train", "--algo", "sac", "--env", "cartpole-cost"]
    cmd += ["--steps", "1000", "--no-progress", "--compile-cache", str(cache)] + TINY
    env = subprocess_env()
    env.pop("JAX_COMPILATION_CACHE_DIR", None)  # not the test session's cache (conftest.py)
    for name in ("a", "b"):
        done = subprocess.run(cmd + ["--out", str(tmp_path / name)], env=env, capture_output=True)
        assert done.returncode == 0, done.stderr.decode()[-2000:]
        if name == "a":
            entries = [p for p in cache.iterdir() if not p.name.startswith(".")]
            assert entries, "nothing was written to the compile cache"
    a = runs.read_metrics(tmp_path / "a" / runs.METRICS)
    b = runs.read_metrics(tmp_path / "b" / runs.METRICS)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    blocker = tmp_path / "file"
    blocker.write_text("")
    rc = cli.main(["train", "--algo", "sac", "--env", "cartpole-cost", "--out", str(tmp_path / "c"),
                   "--compile-cache", str(blocker / "sub")])  # fmt: skip
    assert rc == 2 and not (tmp_path / "c").exists()
    assert "compile cache" in capsys.readouterr().err
