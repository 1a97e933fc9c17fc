"""Tests of ``lyajax.parallel``: seed- and env-axis sharding, bad input.

The multi-device checks need 4 host devices, which exist only if ``XLA_FLAGS`` is set
before jax is imported, so they run ``tests/parallel_check.py`` in two subprocesses (in
parallel, one per CPU core) once per module and assert on the JSON it writes. The
references are the plain one-device ``jax.jit(jax.vmap(trainer.train))`` / ``jax.jit``
runs of the same trainers, computed in the same subprocess.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import parallel

HELPER = Path(__file__).with_name("parallel_check.py")
#: One xdist worker runs the module (``make test``: ``--dist loadgroup``), so the ``multi``
#: subprocesses run once, not once per worker that gets one of its tests.
pytestmark = pytest.mark.xdist_group("test_parallel")


@pytest.fixture(scope="module")
def multi(tmp_path_factory) -> dict:
    """Results of the 4-device checks (LAC seeds | PPO seeds + env sharding)."""
    out_dir = tmp_path_factory.mktemp("parallel")
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)
    jobs = []
    for part in ("lac", "ppo,env"):
        path = out_dir / f"{part.replace(',', '_')}.json"
        cmd = [sys.executable, str(HELPER), str(path), part]
        jobs.append((path, subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)))
    results: dict = {}
    for path, proc in jobs:
        _, err = proc.communicate(timeout=1200)
        assert proc.returncode == 0, err[-4000:]
        results.update(json.loads(path.read_text()))
    return results


@pytest.mark.parametrize("algo", ["lac", "ppo"])
def test_sharded_seeds_equal_unsharded(multi, algo):
    assert multi["num_devices"] == 4 and multi["mesh_size"] == 4
    assert multi[f"{algo}_shape_equal"]
    assert multi[f"{algo}_metric_spec"] == "P('devices',)"  # really split over the seeds
    # float32 training over a few hundred steps: equal up to reduction order
    assert multi[f"{algo}_metrics_diff"] < 1e-3, multi[f"{algo}_metrics_diff"]
    assert multi[f"{algo}_carry_diff"] < 1e-4, multi[f"{algo}_carry_diff"]
    assert np.isfinite(multi[f"{algo}_eval_return"])


@pytest.mark.parametrize("algo", ["lac", "ppo"])
def test_uneven_seeds_are_padded_explicitly(multi, algo):
    warning = multi[f"{algo}_pad_warning"]
    assert warning and "positions [3]" in warning[0] and "dropped" in warning[0]
    assert multi[f"{algo}_pad_shape"][0] == 3  # padded seed removed from the results
    assert multi[f"{algo}_pad_diff"] < 1e-3
    assert "num_seeds = 3" in multi[f"{algo}_nopad_error"]
    assert "multiple of 4" in multi[f"{algo}_nopad_error"]


def test_env_sharded_ppo_update_equals_unsharded(multi):
    assert multi["update_input_spec"] == "P(None, 'devices')"
    assert multi["update_params_scale"] > 1e-4  # the update moved the params
    assert multi["update_params_diff"] < 1e-5
    assert multi["update_metrics_diff"] < 1e-4


def test_mean_loss_over_env_shards_all_reduces_gradient(multi):
    assert multi["grad_collectives"].get("all-reduce", 0) >= 1
    assert multi["grad_scale"] > 1e-3
    assert multi["grad_diff"] < 1e-6 * max(1.0, multi["grad_scale"]) * 10


def test_env_sharded_ppo_training_equals_unsharded(multi):
    assert multi["train_env_spec"] == "P('devices',)"  # env states stay split
    assert multi["train_env_collectives"]  # cross-device traffic really happens
    assert multi["train_env_metrics_diff"] < 1e-3
    assert multi["train_env_params_diff"] < 1e-5


def test_bad_device_and_env_counts_raise(multi):
    assert "devices = 5" in multi["too_many_error"] and "1..4" in multi["too_many_error"]
    assert "num_envs = 6" in multi["odd_envs_error"]


# ---- one-device tests in this process ----


def test_parse_devices():
    assert parallel.parse_devices("all") is None
    assert parallel.parse_devices(None) is None
    assert parallel.parse_devices("3") == 3
    for bad in ("0", "-2", "two", 0, 1.5, True):
        with pytest.raises(ValueError, match="devices"):
            parallel.parse_devices(bad)


def test_make_mesh_bounds():
    n = jax.device_count()
    assert parallel.make_mesh("all").devices.size == n
    assert parallel.make_mesh(1).axis_names == (parallel.AXIS,)
    with pytest.raises(ValueError, match=rf"devices = {n + 1} but only {n}"):
        parallel.make_mesh(n + 1)
    with pytest.raises(ValueError, match="non-empty"):
        parallel.make_mesh([])


def test_shard_seeds_one_device_matches_vmap():
    mesh = parallel.make_mesh(1)
    fn = lambda k, x: (jax.random.normal(k, (3,)) * x, {"s": x.sum()})
    keys = jax.random.split(jax.random.key(0), 5)
    xs = jnp.arange(10.0).reshape(5, 2)[:, :1]
    sharded = parallel.shard_seeds(fn, mesh, pad=False)
    assert sharded.compile(keys, xs) >= 0.0
    got, want = sharded(keys, xs), jax.jit(jax.vmap(fn))(keys, xs)
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-6), got, want)
    with pytest.raises(ValueError, match="leading"):
        sharded(keys, xs[:4])


def test_padding_helpers():
    assert parallel.padded_size(10, 4) == 12 and parallel.padded_size(8, 4) == 8
    x = jnp.arange(6.0).reshape(3, 2)
    np.testing.assert_array_equal(parallel._pad_rows(x, 2)[3:], np.array([[4.0, 5.0]] * 2))
