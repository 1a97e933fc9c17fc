"""A run whose physics diverges on more than 1 % of a chunk's env steps stops with an error
naming env, seed and env step, and keeps every finished row (``lyajax.train.divergence``)."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import driver, runs
from lyajax import metrics as M
from lyajax.train import divergence
from lyajax.types import Trainer

SPE = 1000  # env steps per chunk


def test_rate_error_names_the_first_offending_seed_and_step(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"env": "halfcheetah-safe-fast"}))
    counts = np.array([[0.0, 10.0, 50.0], [0.0, 11.0, 0.0]])  # [seeds, chunks]
    m = {M.DIVERGED: counts}
    msg = divergence.rate_error(m, [0, 7], [1000, 2000, 3000], SPE, tmp_path)
    assert "halfcheetah-safe-fast" in msg and "seed 7" in msg and "env step 2000" in msg
    assert "11 of the 1000" in msg and "limit 1%" in msg
    assert divergence.rate_error({M.DIVERGED: counts[:, :1]}, [0, 7], [1000], SPE) is None
    assert divergence.rate_error({"eval/return": counts}, [0, 7], [1, 2, 3], SPE) is None
    assert "the env" in divergence.rate_error(m, [0, 7], [1, 2, 3], SPE, tmp_path / "none")


def _trainer(diverged_per_chunk):
    """Chunks of SPE steps whose ``train/diverged`` follows ``diverged_per_chunk``."""
    table = jnp.asarray(diverged_per_chunk, jnp.float32)

    def init(key, hp=None):
        return {"chunk": jnp.zeros((), jnp.int32)}

    def run(carry, num_chunks):
        def chunk(c, _):
            i = c["chunk"]
            out = {M.DIVERGED: table[i], M.EVAL_RETURN: jnp.float32(1), M.ENV_STEPS: (i + 1) * SPE}
            return {"chunk": i + 1}, out

        return jax.lax.scan(chunk, carry, None, length=int(num_chunks))

    train = lambda key, hp=None: run(init(key), len(diverged_per_chunk))
    return Trainer(init=init, run=run, train=train, num_evals=len(table), steps_per_eval=SPE)


def test_driver_stops_above_the_rate_and_keeps_the_rows(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"env": "ant-safe-fast"}))
    trainer = _trainer([3.0, 10.0, 11.0, 0.0])  # 0.3 %, 1.0 % (allowed), 1.1 % (stops)
    with pytest.raises(driver.DivergedError, match=r"ant-safe-fast.*seed 5.*env step 3000"):
        driver.train_run(tmp_path, trainer, [5], checkpoint_secs=0.0, progress=False)
    rows = (tmp_path / runs.METRICS).read_text().strip().splitlines()
    assert len(rows) == 1 + 3  # header + the three finished chunks, the offending one included
    assert M.DIVERGED in rows[0]
