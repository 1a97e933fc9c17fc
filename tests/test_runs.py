"""Run-directory I/O: seeds specs, --out protection, metrics.csv, checkpoints, params."""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import checkpoints, runs


def test_parse_seeds():
    assert runs.parse_seeds("0-9") == list(range(10))
    assert runs.parse_seeds("0,3,5") == [0, 3, 5]
    assert runs.parse_seeds("0-2, 7") == [0, 1, 2, 7]
    for bad in ("", "a", "3-1", "-1", "1,1", "0-2,2"):
        with pytest.raises(ValueError, match="--seeds"):
            runs.parse_seeds(bad)


def test_prepare_run_dir(tmp_path):
    out = runs.prepare_run_dir(tmp_path / "a" / "b")
    assert out.is_dir()
    runs.prepare_run_dir(out)  # empty: fine
    (out / runs.METRICS).write_text("x")
    (out / "keep.txt").write_text("y")
    with pytest.raises(runs.RunDirError, match="not empty.*--resume.*--force"):
        runs.prepare_run_dir(out)
    runs.prepare_run_dir(out, force=True)
    assert not (out / runs.METRICS).exists() and (out / "keep.txt").exists()
    with pytest.raises(runs.RunDirError, match="not a directory"):
        runs.prepare_run_dir(out / "keep.txt")


def test_read_config_errors(tmp_path):
    with pytest.raises(runs.RunDirError, match="config.json not found"):
        runs.read_config(tmp_path)
    (tmp_path / runs.CONFIG).write_text("{")
    with pytest.raises(runs.RunDirError, match="not valid JSON"):
        runs.read_config(tmp_path)


def test_metrics_log_roundtrip(tmp_path):
    log = runs.MetricsLog(tmp_path / runs.METRICS, seeds=[3, 5])
    m = {"train/x": np.array([[1.0, 2.0], [3.0, 4.0]], np.float32),
         "eval/cost": np.array([[0.1, 0.2], [0.3, np.nan]], np.float32)}  # fmt: skip
    log.append(m, [100, 200])
    log.flush()
    table = runs.read_metrics(log.path)
    assert list(table) == ["seed", "env_steps", "eval/cost", "train/x"]
    np.testing.assert_array_equal(table["seed"], [3, 5, 3, 5])
    np.testing.assert_array_equal(table["env_steps"], [100, 100, 200, 200])
    # float32 values survive the text round trip exactly
    np.testing.assert_array_equal(
        table["eval/cost"].astype(np.float32), np.float32([0.1, 0.3, 0.2, np.nan])
    )
    assert runs.first_nan(m, [3, 5], [100, 200]) == ("eval/cost", 5, 200)
    again = runs.MetricsLog(log.path, seeds=[3, 5])
    again.load(1)
    assert again.num_evals == 1 and again.rows == log.rows[:2]
    with pytest.raises(runs.RunDirError, match="holds 4 rows; the checkpoint needs 6"):
        again.load(3)
    with pytest.raises(ValueError, match=r"metric 'eval/cost' has shape \(2,\)"):
        log.append({"eval/cost": np.zeros(2), "train/x": np.zeros(2)}, [300])


def test_read_metrics_malformed(tmp_path):
    f = tmp_path / runs.METRICS
    f.write_text("seed,env_steps,eval/cost\n0,100,1.0\n0,200\n")
    with pytest.raises(runs.RunDirError, match="line 3: malformed row"):
        runs.read_metrics(f)
    f.write_text("a,b\n")
    with pytest.raises(runs.RunDirError, match="seed,env_steps"):
        runs.read_metrics(f)


def _carry():
    keys = jax.vmap(jax.random.key)(jnp.arange(2, dtype=jnp.uint32))
    return {"key": keys, "w": jnp.arange(6.0).reshape(2, 3), "n": jnp.array([1, 2], jnp.int32)}


def test_checkpoint_roundtrip(tmp_path):
    carry = _carry()
    path = tmp_path / runs.CHECKPOINT
    checkpoints.save_checkpoint(path, carry, {"evals_done": 4})
    template = jax.eval_shape(lambda: carry)
    back, meta = checkpoints.load_checkpoint(path, template)
    assert meta["evals_done"] == 4
    assert jax.tree.structure(back) == jax.tree.structure(carry)
    np.testing.assert_array_equal(
        jax.random.key_data(back["key"]), jax.random.key_data(carry["key"])
    )
    np.testing.assert_array_equal(back["w"], carry["w"])
    assert back["n"].dtype == jnp.int32
    # same key => same random numbers after restore
    np.testing.assert_array_equal(
        jax.random.normal(back["key"][1], (3,)), jax.random.normal(carry["key"][1], (3,))
    )
    assert not list(tmp_path.glob(".*tmp*"))  # no temp files left behind


class _Static:
    """Static node data whose repr carries its memory address (as MJX's contact fields do)."""

    def __eq__(self, other):
        return isinstance(other, _Static)

    def __hash__(self):
        return 0


def test_checkpoint_matches_static_data_at_another_address(tmp_path):
    """A checkpoint written by one process loads in another, where the same static node
    data lives at another address (an MJX Ant run resumed in a new process)."""
    jax.tree_util.register_pytree_node(
        _Node, lambda n: ((n.x,), n.static), lambda static, xs: _Node(xs[0], static)
    )
    path = tmp_path / runs.CHECKPOINT
    saved, template = _Node(jnp.ones(3), _Static()), _Node(jnp.zeros(3), _Static())
    assert str(jax.tree.structure(saved)) != str(jax.tree.structure(template))  # addresses
    checkpoints.save_checkpoint(path, {"sim": saved}, {"evals_done": 1})
    back, _ = checkpoints.load_checkpoint(path, jax.eval_shape(lambda: {"sim": template}))
    np.testing.assert_array_equal(back["sim"].x, np.ones(3))


class _Node:
    def __init__(self, x, static):
        self.x, self.static = x, static


def test_checkpoint_errors(tmp_path):
    carry = _carry()
    template = jax.eval_shape(lambda: carry)
    path = tmp_path / runs.CHECKPOINT
    with pytest.raises(checkpoints.CheckpointError, match=f"checkpoint {path} not found"):
        checkpoints.load_checkpoint(path, template)
    checkpoints.save_checkpoint(path, carry, {"evals_done": 1})
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # truncated (a crash mid-copy, a full disk)
    with pytest.raises(checkpoints.CheckpointError, match=f"checkpoint {path} is corrupt"):
        checkpoints.load_checkpoint(path, template)
    checkpoints.save_checkpoint(path, carry, {"evals_done": 1})
    other = jax.eval_shape(lambda: {**carry, "w": jnp.zeros((2, 4))})
    with pytest.raises(checkpoints.CheckpointError, match="does not match"):
        checkpoints.load_checkpoint(path, other)


def test_save_params(tmp_path):
    tree = {"actor": [{"w": jnp.ones((2, 3)), "b": jnp.zeros(3)}], "log_alpha": jnp.float32(0.5)}
    checkpoints.save_params(tmp_path / runs.PARAMS, tree)
    with np.load(tmp_path / runs.PARAMS) as z:
        assert sorted(z.files) == ["['actor'][0]['b']", "['actor'][0]['w']", "['log_alpha']"]
        np.testing.assert_array_equal(z["['actor'][0]['w']"], np.ones((2, 3)))


def test_seeds_within_uint32():
    assert runs.parse_seeds(str(runs.MAX_SEED)) == [2**32 - 1]
    with pytest.raises(ValueError, match=r"seed 4294967296 is outside the allowed range \[0, "):
        runs.parse_seeds("0,4294967296")


def test_out_dir_below_a_file(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(runs.RunDirError, match="is a file, not a directory"):
        runs.check_out_dir(tmp_path / "f" / "a" / "b")
    with pytest.raises(runs.RunDirError, match="is a file"):
        runs.prepare_run_dir(tmp_path / "f" / "a")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


def test_remove_stale_temps(tmp_path):
    dead = tmp_path / f".{runs.CHECKPOINT}.tmp999999999"
    ours = tmp_path / f".{runs.METRICS}.tmp{os.getpid()}"
    alive = tmp_path / f".{runs.CONFIG}.tmp{os.getppid()}"
    other = tmp_path / ".notes.txt.tmp1"  # not a run file: never touched
    for p in (dead, ours, alive, other):
        p.write_bytes(b"")
    assert sorted(runs.remove_stale_temps(tmp_path)) == sorted([dead, ours])
    assert alive.exists() and other.exists()
    assert runs.remove_stale_temps(tmp_path, any_pid=True) == [alive]


def test_read_resume_config_names_missing_keys(tmp_path):
    (tmp_path / runs.CONFIG).write_text('{"algo": "sac"}')
    with pytest.raises(runs.RunDirError, match="lacks 'env', 'sets'"):
        runs.read_resume_config(tmp_path)
    (tmp_path / runs.CONFIG).write_text("[1, 2]")
    with pytest.raises(runs.RunDirError, match="expected a JSON object"):
        runs.read_config(tmp_path)


def test_crash_during_checkpoint_write_keeps_the_previous_one(tmp_path, monkeypatch):
    """A write that dies half way (kill, full disk) leaves the old file and no temp file."""
    carry = _carry()
    path = tmp_path / runs.CHECKPOINT
    checkpoints.save_checkpoint(path, carry, {"evals_done": 1})
    before = path.read_bytes()

    def half_then_die(f, **arrays):
        f.write(b"PK\x03\x04 half a zip")
        raise OSError("No space left on device")

    monkeypatch.setattr(np, "savez", half_then_die)
    with pytest.raises(OSError, match="No space"):
        checkpoints.save_checkpoint(path, {**carry, "w": carry["w"] + 1}, {"evals_done": 2})
    assert path.read_bytes() == before
    assert not list(tmp_path.glob(".*tmp*"))
    back, meta = checkpoints.load_checkpoint(path, jax.eval_shape(lambda: carry))
    assert meta["evals_done"] == 1
