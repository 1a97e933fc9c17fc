"""``lyajax certify`` on run directories: files and columns, bad input, a trained LAC run.

The fast tests write a genuine run directory (``config.json`` from ``cli.config_record``,
``params.npz`` of the agents' initial states, read back by ``load_run``) without training,
so no trainer is compiled; the heavy test trains a tiny LAC run as tests/test_eval_cli.py does.
"""

from __future__ import annotations

import csv
import json
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax import checkpoints, cli, driver, runs
from lyajax.certify.command import CSV_COLUMNS
from lyajax.evaluation.loading import eval_env

TINY = ["actor_hidden=16,16", "lyapunov_hidden=16,16", "eval_every=500", "warmup_steps=200",
        "eval_episodes=2", "grad_steps_per_iter=4", "batch_size=32",
        "env.max_steps=30"]  # fmt: skip


#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``run_dir``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_certify_cli")


def untrained_run(path, algo="lac", env="cartpole-cost", sets=TINY, seeds=(0, 1), steps=1000):
    """A run directory as ``lyajax train`` writes it, with random weights instead of trained
    ones (filled in numpy: an eager ``agent.init`` costs seconds of per-op compiles) and the
    agent's own hyperparameters (alpha3, gamma, ...)."""
    built = cli.build(algo, env, list(sets), steps)
    path.mkdir(parents=True)
    record = cli.config_record(built, list(seeds), 1)
    runs.write_json(path / runs.CONFIG, record)
    e = eval_env(record, built.configs, None, ())[0]
    keys = jax.vmap(jax.random.key)(jnp.arange(len(seeds), dtype=jnp.uint32))
    template = driver._agent_state(jax.eval_shape(jax.vmap(built.trainer.init), keys))
    cfg = built.configs["agent"]
    try:
        hparams = cfg.hparams(e.action_size)
    except TypeError:  # on-policy configs take no action size
        hparams = cfg.hparams()
    rng = np.random.default_rng(0)
    fill = lambda x: rng.normal(0, 0.3, x.shape) if x.dtype.kind == "f" else np.zeros(x.shape)
    state = jax.tree.map(lambda x: fill(x).astype(x.dtype), template)
    hp = jax.tree.map(lambda h, x: np.broadcast_to(np.asarray(h, x.dtype), x.shape),
                      hparams, template.hparams)  # fmt: skip
    state = state._replace(hparams=hp)
    if hasattr(state, "obs_stats"):  # on-policy: a valid normaliser (positive variances)
        state = state._replace(obs_stats=jax.tree.map(np.ones_like, state.obs_stats))
    checkpoints.save_params(path / runs.PARAMS, state)
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return untrained_run(tmp_path_factory.mktemp("certify") / "lac")


def test_certify_writes_json_csv_png(run_dir, capsys):
    argv = ["certify", str(run_dir), "--episodes", "4", "--no-search", "--name", "c"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "lac cartpole-cost: MSS condition on cost, 4 episodes per seed" in out
    record = json.loads((run_dir / "certify" / "c.json").read_text())
    assert record["algo"] == "lac" and record["mode"] == "mss" and record["policy"] == "params.npz"
    assert [s["seed"] for s in record["seeds"]] == [0, 1]
    s0 = record["seeds"][0]
    assert 0.0 <= s0["violation_rate"] <= 1.0 and s0["checked"] == s0["transitions"] > 0
    assert s0["alpha3"] == pytest.approx(1.0) and s0["gamma"] == pytest.approx(0.99)
    assert sum(s0["residual_histogram"]["counts"]) == s0["checked"]
    assert {"alpha1", "alpha2", "bound_a7", "alpha3_margin_pointwise"} <= set(s0)
    assert "horizon_sum" not in s0  # only for N-step-sum critics
    assert "versions" in record and record["timing"]["transitions"] > 0
    with open(run_dir / "certify" / "c.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == CSV_COLUMNS and [r["seed"] for r in rows] == ["0", "1"]
    assert float(rows[0]["violation_rate"]) == pytest.approx(s0["violation_rate"])
    assert (run_dir / "certify" / "c.png").stat().st_size > 5000
    assert cli.main(argv) == 2  # exists: needs --force
    assert "use --force" in capsys.readouterr().err


def test_horizon_critic_gets_the_exact_sum_check(tmp_path, capsys):
    sets = [*TINY, "lyapunov=horizon", "agent.horizon=3", "train.horizon=3", "alpha3=0.8"]
    run = untrained_run(tmp_path / "h3", sets=sets, seeds=(0,))
    assert cli.main(["certify", str(run), "--episodes", "4", "--no-search"]) == 0
    assert "3-step sum: fit corr" in capsys.readouterr().out
    h = json.loads((run / "certify" / "certificate.json").read_text())["seeds"][0]["horizon_sum"]
    assert h["horizon"] == 3 and h["samples"] > 0
    assert h["exact_sum_margin_expectation"] < 1.0  # a cost that never reaches exactly 0


def test_bad_input_is_exit_2(run_dir, tmp_path, capsys):
    assert cli.main(["certify", str(tmp_path / "nothing")]) == 2
    assert "no such run directory" in capsys.readouterr().err
    sac = tmp_path / "sac"
    shutil.copytree(run_dir, sac)
    record = json.loads((sac / runs.CONFIG).read_text())
    (sac / runs.CONFIG).write_text(json.dumps(record | {"algo": "sac"}))
    assert cli.main(["certify", str(sac)]) == 2
    err = capsys.readouterr().err
    assert "'sac' has no Lyapunov critic to certify; supported: lac, lsac, lddpg, lppo" in err
    assert cli.main(["certify", str(run_dir), "--slice", "2", "--name", "x"]) == 2
    assert "expected two dims" in capsys.readouterr().err
    assert cli.main(["certify", str(run_dir), "--episodes", "0", "--name", "x"]) == 2
    assert "--episodes 0: must be >= 1" in capsys.readouterr().err


@pytest.mark.heavy
def test_trained_lac_run_with_search(tmp_path, capsys):
    out = tmp_path / "lac"
    argv = ["train", "--algo", "lac", "--env", "cartpole-cost", "--seeds", "0-1", "--steps",
            "1000", "--out", str(out), "--no-progress", "--checkpoint-secs", "0"]  # fmt: skip
    assert cli.main(argv + [a for s in TINY for a in ("--set", s)]) == 0
    assert cli.main(["certify", str(out), "--episodes", "50", "--starts", "8",
                     "--search-steps", "10"]) == 0  # fmt: skip
    record = json.loads((out / "certify" / "certificate.json").read_text())
    adv = record["seeds"][0]["adversarial"]
    lo, hi, worst = (np.asarray(adv[k]) for k in ("box_low", "box_high", "worst_state"))
    assert np.all(lo - 1e-5 <= worst) and np.all(worst <= hi + 1e-5)
    assert adv["max_residual_fresh_keys"] >= record["seeds"][0]["residual_quantiles"]["0"]
    assert record["timing"]["slice_dims"] == [2, 3]
