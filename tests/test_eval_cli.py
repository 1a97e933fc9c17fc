"""``lyajax eval`` on a real (tiny) LAC run: files, options, and bad input."""

from __future__ import annotations

import hashlib
import json
import shutil

import pytest

from lyajax import cli
from tests.cli_process import cli_main_in_subprocess

TINY = ["--set", "actor_hidden=16,16", "--set", "lyapunov_hidden=16,16",
        "--set", "eval_every=500", "--set", "warmup_steps=200", "--set", "eval_episodes=2",
        "--set", "grad_steps_per_iter=4", "--set", "batch_size=32",
        "--set", "env.max_steps=60"]  # fmt: skip
#: One xdist worker runs the module (``--dist loadgroup``): ``run_dir`` trains once.
pytestmark = pytest.mark.xdist_group("test_eval_cli")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A tiny trained LAC run, trained in a fresh process (``tests.cli_process.CliProcess``:
    XLA:CPU's LLVM at -O0 halves its compile); the eval tests read only its files."""
    out = tmp_path_factory.mktemp("eval") / "lac"
    argv = ["train", "--algo", "lac", "--env", "cartpole-cost", "--seeds", "0-1"]
    argv += ["--steps", "1000", "--out", str(out), "--no-progress", "--checkpoint-secs", "0"]
    assert cli_main_in_subprocess([argv + TINY]) == [0]
    return out


def _hashes(run_dir):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in run_dir.iterdir()
            if p.is_file()}  # fmt: skip


def test_eval_impulse_writes_only_eval_files(run_dir, capsys):
    before = _hashes(run_dir)
    rc = cli.main(["eval", str(run_dir), "--episodes", "3", "--impulse", "0,500",
                   "--impulse-at", "10", "--name", "imp"])  # fmt: skip
    assert rc == 0
    assert _hashes(run_dir) == before  # training files untouched
    out = capsys.readouterr().out
    assert "impulse F=500" in out and "death = the env ended" in out
    record = json.loads((run_dir / "eval" / "imp.json").read_text())
    assert record["policy"] == "params.npz" and record["episodes_per_seed"] == 3
    rows = {c["label"]: c for c in record["conditions"]}
    assert rows["impulse F=500"]["overall"]["death_rate"]["mean"] == 1.0  # 500 N: always falls
    assert (
        rows["impulse F=0"]["overall"]["length"]["mean"]
        > rows["impulse F=500"]["overall"]["length"]["mean"]
    )
    assert len(rows["impulse F=0"]["per_seed"]["return"]) == 2
    csv_lines = (run_dir / "eval" / "imp.csv").read_text().splitlines()
    assert csv_lines[0].startswith("condition,seed,return") and len(csv_lines) == 1 + 2 * 3
    assert (run_dir / "eval" / "imp_episodes.npz").is_file()


def test_eval_checkpoint_sweep_sinusoid_recovery_render(run_dir, tmp_path, capsys):
    gif = tmp_path / "ep.gif"
    rc = cli.main(["eval", str(run_dir), "--checkpoint", "--seeds", "1", "--episodes", "2",
                   "--sinusoid", "5", "--period", "4,8", "--sweep-param", "length=0.5,1.0",
                   "--recovery", "--render", str(gif), "--name", "mix"])  # fmt: skip
    assert rc == 0
    record = json.loads((run_dir / "eval" / "mix.json").read_text())
    assert record["policy"].startswith("checkpoint.npz (env step 1000")
    labels = [c["label"] for c in record["conditions"]]
    assert labels == ["sinusoid A=5 P=4 length=0.5", "sinusoid A=5 P=4 length=1",
                      "sinusoid A=5 P=8 length=0.5", "sinusoid A=5 P=8 length=1"]  # fmt: skip
    assert record["conditions"][0]["seeds"] == [1]
    assert "entry step" in capsys.readouterr().out
    assert gif.stat().st_size > 1000


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--impulse", "-5"], "impulse = -5.0: must be a finite number >= 0"),
        (["--impulse", "80,nan"], "values must be finite"),
        (["--impulse", "80", "--impulse-at", "60"], "beyond the episode length 60"),
        (["--sinusoid", "5"], "--sinusoid needs --period"),
        (["--sinusoid", "5", "--period", "0"], "must be > 0 env steps"),
        (["--sweep-param", "lenght=1,2"], "fields: gravity, masscart"),
        (["--sweep-param", "length"], "expected FIELD=v1,v2"),
        (["--set", "bogus=1"], "bogus"),
        (["--env", "quadrotor-cost"], "sizes (16, 6) differ from the run's cartpole-cost (4, 1)"),
        (["--env", "nope"], "unknown environment"),
        (["--seeds", "7"], "not trained in this run"),
        (["--episodes", "0"], "--episodes 0: must be >= 1"),
        (["--render", "x.png"], "expected a .gif or .mp4"),
    ],
)
def test_eval_bad_input(run_dir, capsys, extra, message):
    before = (
        sorted(p.name for p in (run_dir / "eval").glob("*")) if (run_dir / "eval").exists() else []
    )
    assert cli.main(["eval", str(run_dir), "--name", "bad", *extra]) == 2
    assert message in capsys.readouterr().err
    after = (
        sorted(p.name for p in (run_dir / "eval").glob("*")) if (run_dir / "eval").exists() else []
    )
    assert after == before


def test_eval_missing_and_corrupt_params(run_dir, tmp_path, capsys):
    assert cli.main(["eval", str(tmp_path / "nothing")]) == 2
    assert "not a lyajax run directory" in capsys.readouterr().err
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    (copy / "params.npz").unlink()
    assert cli.main(["eval", str(copy)]) == 2
    assert "has not finished" in capsys.readouterr().err
    (copy / "params.npz").write_bytes(b"not a zip file")
    assert cli.main(["eval", str(copy)]) == 2
    assert "corrupt or unreadable" in capsys.readouterr().err


def test_eval_refuses_to_overwrite(run_dir, capsys):
    argv = ["eval", str(run_dir), "--episodes", "1", "--name", "twice"]
    assert cli.main(argv) == 0
    assert cli.main(argv) == 2
    assert "exists; choose another --name or use --force" in capsys.readouterr().err
    assert cli.main([*argv, "--force"]) == 0
