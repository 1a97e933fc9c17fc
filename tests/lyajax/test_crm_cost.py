"""The learned safety cost of thesis §4-4 as a traced env hook: ``SafetyCostHook`` with
``crm.nearest_class_cost`` on CartPole-Safe (CI), the class-balanced fit and the
``experiments/crm_cost.py`` quick path (heavy: a CRM fit compile; two LSAC trainer
compiles)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_jax
from envs_jax.wrappers import CostHookParams, SafetyCostHook
from lyajax.models import crm


def _model(key, safe_mean, unsafe_mean) -> crm.CostModel:
    params = crm.init(key, 4, 2, hidden=(8,))
    return crm.CostModel(
        params,
        obs_mean=jnp.asarray([2.0, 0.0, 0.0, 0.0]),
        obs_scale=jnp.asarray([1.5, 1.0, 0.5, 1.0]),
        safe_mean=jnp.asarray(safe_mean, jnp.float32),
        safe_std=jnp.asarray([1.0, 0.8]),
        unsafe_mean=jnp.asarray(unsafe_mean, jnp.float32),
        unsafe_std=jnp.asarray([0.6, 1.1]),
    )


def _by_hand(m: crm.CostModel, obs: np.ndarray) -> float:
    """The cost from the encoder's output and the diagonal W2 formula, in numpy."""
    mean, std = (np.asarray(v) for v in crm.encode(m.crm, (obs - m.obs_mean) / m.obs_scale))
    sm, ss, um, us = (np.asarray(v) for v in m[3:])

    def w2(m1, s1, m2, s2):
        return np.sqrt(np.sum((m1 - m2) ** 2) + np.sum((s1 - s2) ** 2))

    gap = w2(sm, ss, um, us)
    return float(np.clip((w2(mean, std, sm, ss) - w2(mean, std, um, us)) / gap, 0.0, 1.0))


def test_hook_puts_the_crm_cost_into_safety_cost_with_traced_params():
    env, params = envs_jax.make("cartpole-safe")
    hooked = SafetyCostHook(env, crm.nearest_class_cost)
    assert hooked.obs_size == 4 and hooked.max_steps == env.max_steps  # forwarded
    key = jax.random.key(3)
    start = np.asarray([3.9, 0.5, 0.05, -0.1], np.float32)  # a hand-made state
    probe = _model(key, [0, 0], [0, 0])
    near = np.asarray(crm.encode(probe.crm, (start - probe.obs_mean) / probe.obs_scale)[0])
    # unsafe representation at the hand-made state's encoding and the safe one far off: a
    # positive cost after one small step; with the classes swapped: 0
    models = [_model(key, near + 5.0, near), _model(key, near, near + 5.0)]
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *models)

    @jax.jit
    def both(models):  # one program, the CRM an input (vmapped), not a constant
        def one(model):
            p = CostHookParams(params, model)
            s0 = hooked.reset(jax.random.key(0), p)
            s0 = s0._replace(obs=jnp.asarray(start), sim=jnp.asarray(start))
            return s0, hooked.step(jax.random.key(1), s0, jnp.asarray([1.0]), p)

        s0, nxt = jax.vmap(one)(models)
        plain_s0 = jax.tree.map(lambda x: x[0], s0)._replace(info=env.reset(key, params).info)
        return s0, nxt, env.step(jax.random.key(1), plain_s0, jnp.asarray([1.0]), params)

    s0, nxt, plain = both(stacked)
    assert set(s0.info) == set(nxt.info) == set(plain.info) | {"true_safety_cost"}
    np.testing.assert_allclose(nxt.obs[0], plain.obs, rtol=1e-6)  # dynamics untouched
    assert float(nxt.reward[0]) == pytest.approx(float(plain.reward), rel=1e-6)
    np.testing.assert_allclose(nxt.info["true_safety_cost"], [plain.safety_cost] * 2, rtol=1e-6)
    assert float(plain.safety_cost) > 0.0  # |x| > 3.2: the hand-written cost is on
    for i, m in enumerate(models):
        want = _by_hand(m, np.asarray(plain.obs))
        assert float(nxt.safety_cost[i]) == pytest.approx(want, rel=1e-5, abs=1e-6)
    assert float(nxt.safety_cost[0]) > 0.0 and float(nxt.safety_cost[1]) == 0.0
    assert np.all(np.asarray(s0.info["true_safety_cost"]) == 0.0)


@pytest.mark.heavy
def test_cost_model_from_labelled_states_separates_the_band():
    """A short CRM fit on states labelled by CartPole-Safe's band (|x| > 3.2): the cost is 0
    well inside, positive well outside (a 300-step fit; about 19 s on the loaded 2-core
    box, so heavy: test_crm.py's fit runs in CI)."""
    rng = np.random.default_rng(0)
    x = rng.uniform([-1.0, -1, -0.2, -1], [7.0, 1, 0.2, 1], (1000, 4)).astype(np.float32)
    unsafe = np.abs(x[:, 0]) > 3.2
    valid = np.arange(1000) < 900  # the last rows are "unfilled" and ignored
    fit = jax.jit(
        lambda k: crm.fit_cost_model(k, x, unsafe, valid, hidden=(16,), steps=300, resample=2048)
    )
    model, losses = fit(jax.random.key(0))
    assert float(losses[-50:].mean()) < float(losses[:50].mean())
    probe = np.zeros((4, 4), np.float32)
    probe[:, 0] = [0.5, 1.5, 5.5, 6.5]
    cost = np.asarray(jax.vmap(crm.nearest_class_cost, in_axes=(None, 0))(model, probe))
    assert cost[0] == 0.0 and cost[1] == 0.0
    assert cost[2] > 0.0 and cost[3] > 0.0
    np.testing.assert_allclose(model.obs_mean, x[:900].mean(0), rtol=1e-4, atol=1e-5)


@pytest.mark.heavy
def test_quick_experiment_runs(tmp_path):
    """``python -m experiments.crm_cost --quick`` on fewer steps (two trainer compiles)."""
    from experiments import crm_cost

    rc = crm_cost.main(["--quick", "--steps", "4000", "--crm-steps", "200", "--episodes", "2",
                        "--results", str(tmp_path)])  # fmt: skip
    assert rc == 0
    import json

    out = json.loads((tmp_path / "crm_cost_quick_2x4000.json").read_text())
    assert (tmp_path / "crm_cost_quick_2x4000.png").stat().st_size > 0
    assert set(out["variants"]) == {"hand", "learned"}
    for v in out["variants"].values():
        assert len(v["final_per_seed"]["eval/return"]) == 2
        assert all(np.isfinite(v["final_per_seed"]["eval/safety_cost"]))
    assert out["crm"]["per_seed"][0]["labels"] == 4000  # every transition of the buffer


def test_plot_redraws_from_json_and_rejects_other_files(tmp_path, capsys):
    """``--plot JSON`` draws the curves of a written result; a JSON that is not one, or a
    missing file, is a usage error naming the file."""
    import json

    from experiments import crm_cost

    rng = np.random.default_rng(0)
    curves = {m: rng.normal(size=(3, 4)).tolist() for m in crm_cost.CURVES}
    out = {"env": "cartpole-safe", "seeds": [0, 1, 2], "date": "2026-12-17",
           "env_steps": [1000, 2000, 3000, 4000],
           "variants": {"hand": {"curves": curves}, "learned": {"curves": curves}}}  # fmt: skip
    good = tmp_path / "crm_cost_quick.json"
    good.write_text(json.dumps(out))
    assert crm_cost.main(["--plot", str(good)]) == 0
    assert good.with_suffix(".png").stat().st_size > 0
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"runs": {}}))
    for bad in (other, tmp_path / "missing.json"):
        with pytest.raises(SystemExit):
            crm_cost.main(["--plot", str(bad)])
        assert str(bad) in capsys.readouterr().err
