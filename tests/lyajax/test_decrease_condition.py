"""The Lyapunov decrease condition has one home: ``losses.lyapunov.decrease_condition``.

Each Lyapunov agent's update is traced once (``jax.eval_shape``: nothing compiles) with
the function replaced by a recording spy; every one of them must reach it. Its two forms
are checked against hand-written means and their gradients.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lyajax.losses import lyapunov as LY
from tests.lyajax import reference_runs as R

LYAPUNOV_ALGOS = ("lac", "lsac", "lddpg", "lppo", "lcpo")


@pytest.mark.parametrize("algo", LYAPUNOV_ALGOS)
def test_every_lyapunov_agent_calls_the_one_decrease_condition(algo, monkeypatch):
    real, forms = LY.decrease_condition, []

    def spy(*args, **kwargs):
        forms.append("ratio" if kwargs.get("ratio", None) is not None else "actor-critic")
        return real(*args, **kwargs)

    monkeypatch.setattr(LY, "decrease_condition", spy)
    monkeypatch.setattr(R, "_run_program", lambda program, key: jax.eval_shape(program, key))
    R.run_update(algo, flatten=False)
    assert forms, f"{algo}.update never called losses.lyapunov.decrease_condition"
    assert set(forms) == ({"ratio"} if algo == "lppo" else {"actor-critic"})


def test_decrease_condition_forms_values_and_gradients():
    k = jax.random.split(jax.random.key(0), 4)
    l_next, l_s, c = (jax.random.normal(kk, (6,)) for kk in k[:3])
    r = 1.0 + 0.5 * jax.random.normal(k[3], (6,))
    np.testing.assert_allclose(
        LY.decrease_condition(l_next, l_s, c, 0.3), np.mean(l_next - l_s + 0.3 * c), rtol=1e-6
    )
    g_next, g_s = jax.grad(LY.decrease_condition, argnums=(0, 1))(l_next, l_s, c, 0.3)
    np.testing.assert_allclose(g_next, np.full(6, 1 / 6), rtol=1e-6)
    assert not np.any(g_s)  # L(s) never carries gradient
    pg = lambda rr, ln: LY.decrease_condition(ln, l_s, c, 0.3, ratio=rr)
    np.testing.assert_allclose(pg(r, l_next), np.mean(r * l_next - l_s + 0.3 * c), rtol=1e-6)
    g_r, g_ln = jax.grad(pg, argnums=(0, 1))(r, l_next)
    np.testing.assert_allclose(g_r, l_next / 6, rtol=1e-6)
    assert not np.any(g_ln)  # policy-gradient form: only through the ratio
    clipped = LY.decrease_condition(l_next, l_s, c, 0.3, ratio=r, clip_eps=0.2)
    pess = np.maximum(r * l_next, np.clip(r, 0.8, 1.2) * l_next)
    np.testing.assert_allclose(clipped, np.mean(pess - l_s + 0.3 * c), rtol=1e-6)


def test_alpha3_rules():
    a, bound = jnp.float32(0.1), jnp.float32(0.2)
    assert float(LY.alpha3_thesis(a, jnp.bool_(True), bound)) == pytest.approx(0.15)
    assert float(LY.alpha3_thesis(a, jnp.bool_(False), bound)) == pytest.approx(0.101)
    assert LY.alpha3_thesis(jnp.float32(0.19), jnp.bool_(True), bound) == bound
    new, run_max = LY.alpha3_code(a, jnp.float32(1.0), jnp.float32(2.0), jnp.float32(1), bound)
    assert (float(new), float(run_max)) == (pytest.approx(0.1515), 2.0)
    new, run_max = LY.alpha3_code(a, jnp.float32(1.0), jnp.float32(2.0), jnp.float32(0), bound)
    assert (float(new), float(run_max)) == (pytest.approx(0.101), 1.0)
