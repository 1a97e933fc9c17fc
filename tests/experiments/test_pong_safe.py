"""experiments/pong_safe.py (Figs. 5-20/5-21): its items are valid; the quick run is heavy."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import envs_jax  # noqa: F401  (first: without its XLA:CPU flags vmapped seeds' QR init hangs)
from experiments import learning, pong_safe
from lyajax import algos, cli
from lyajax.overrides import parse_sets, replace_fields


@pytest.mark.parametrize("exp", [pong_safe.EXPERIMENT, pong_safe.QUICK], ids=["full", "quick"])
def test_items_parse_and_loop_fits(exp):
    """Every --set item names a real field with a valid value, and the loop gives at least
    one evaluation (config sections only: no trainer is traced)."""
    assert set(exp.runs) == {"lppo", "ppo"}
    for run in exp.runs.values():
        algo, env, sets, steps, _ = learning.unpack(run)
        assert env == "pong-safe"
        configs = cli.default_configs(algo, algos.module(algo), env)
        changes, env_overrides = parse_sets(list(sets), configs)
        assert not env_overrides
        train = replace_fields(configs["train"], dict(changes["train"], total_steps=steps))
        assert train.num_evals == (48 if exp is pong_safe.EXPERIMENT else 1)
        replace_fields(configs["agent"], changes["agent"])
    full = pong_safe.EXPERIMENT.runs["lppo"]
    assert full[3] == 20_000_000 and "num_envs=8" in full[2] and "unroll_length=128" in full[2]


@pytest.mark.heavy
def test_quick_run_writes_curves(tmp_path):
    """``python -m experiments.pong_safe --quick`` end to end, in its own process (so that
    envs_jax's XLA:CPU flags precede JAX's backends whatever this process imported)."""
    argv = ["--quick", "--runs", "lppo", "--root", str(tmp_path / "r"), "--results", str(tmp_path)]
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(root))
    cmd = [sys.executable, "-m", "experiments.pong_safe", *argv]
    done = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-2000:]
    data = json.loads((tmp_path / "pong_safe_quick.json").read_text())
    run = data["runs"]["lppo"]
    assert run["finished"] and run["seeds"] == [0, 1]
    for m in pong_safe.METRICS:
        assert len(run["curves"][m]["mean"]) == 1
    assert (tmp_path / "pong_safe_quick.png").stat().st_size > 10_000
