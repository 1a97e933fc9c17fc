"""``benchmarks/mjx_stability.py``: the Poisson bound and a tiny run on a classic env (cheap
compile; the MJX guard itself is tested in ``tests/envs/mjx``)."""

import json

import jax
import pytest

from benchmarks import mjx_stability


def test_poisson_upper_bound_matches_known_values():
    # one-sided 95 % upper limits of a Poisson mean: 2.996 for 0 events, 10.51 for 5
    assert mjx_stability.poisson_upper(0, 1e7) == pytest.approx(2.996, rel=1e-3)
    assert mjx_stability.poisson_upper(5, 1e7) == pytest.approx(10.51, rel=1e-3)
    assert mjx_stability.poisson_upper(1000, 1e7) == pytest.approx(1053, rel=0.01)


def test_tiny_run_writes_a_complete_row(tmp_path):
    out = tmp_path / "stab.json"
    record = mjx_stability.main(["--tiny", "--names", "cartpole-cost", "--out", str(out)])
    saved = json.loads(out.read_text())
    assert saved["rows"] == json.loads(json.dumps(record["rows"]))
    (row,) = saved["rows"]
    assert row["complete"] and row["steps"] == 40 and row["diverged"] == 0
    assert row["implausible"] == 0 and row["peak_qvel_ratio"] is None
    assert saved["environment"]["versions"]["jax"] and saved["config"]["num_envs"] == 4


def test_chunk_counts_the_envs_diverged_steps():
    """With the counting tests' toy env (every 5th step of an episode diverges, truncated)."""
    from tests.lyajax.test_divergence_counting import EVERY, BlowUpEnv

    chunk = jax.jit(mjx_stability.make_chunk(BlowUpEnv(), (), 3, 10))
    states = mjx_stability.placeholder_states(BlowUpEnv(), (), 3)
    states, counts = chunk(jax.random.key(1), states, True)
    assert float(counts["steps"]) == 30 and float(counts["diverged"]) == 30 / EVERY
    assert float(counts["episodes"]) == 30 / EVERY and float(counts["implausible"]) == 0
    assert float(counts["nan_state"]) == 0 and float(counts["peak_qvel_ratio"]) == 0


def test_unknown_name_is_refused_with_the_known_names():
    with pytest.raises(SystemExit, match="unknown env name.*cartpole-cost"):
        mjx_stability.main(["--tiny", "--names", "no-such-env"])
