"""Conjugate gradient, Fisher-vector products, the CPO step and the line search.

References: numpy's linear solver, ``jax.hessian`` and scipy's SLSQP solver of the same
quadratic program (an independent implementation of the CPO subproblem).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import minimize

from lyajax.losses import trust_region as tr

N = 8
MAX_KL = 0.01


def _spd(seed, n=N, cond=20.0):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    eig = np.geomspace(1.0, cond, n)
    return (q * eig) @ q.T


@pytest.fixture(scope="module")
def problem():
    rng = np.random.default_rng(3)
    h = _spd(3)
    g = rng.normal(size=N)
    # the constraint gradient leans on g, so the TRPO step would violate it (active constraint)
    b = g + 0.5 * rng.normal(size=N)
    return h, g, b


def _solve(h, g, b, c):
    hj = jnp.asarray(h, jnp.float32)
    return jax.jit(
        lambda g, b, c: tr.cpo_direction(g, b, c, lambda v: hj @ v, MAX_KL, cg_iters=2 * N)
    )(jnp.asarray(g, jnp.float32), jnp.asarray(b, jnp.float32), jnp.float32(c))


def _scipy_qp(h, g, b, c):
    cons = [
        {"type": "ineq", "fun": lambda x: -(c + b @ x), "jac": lambda x: -b},
        {"type": "ineq", "fun": lambda x: MAX_KL - 0.5 * x @ h @ x, "jac": lambda x: -(h @ x)},
    ]
    x0 = np.zeros(N)
    res = minimize(
        lambda x: -(g @ x),
        x0,
        jac=lambda x: -g,
        constraints=cons,
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 500},
    )
    assert res.success, res.message
    return res.x


def test_conjugate_gradient_solves_random_spd_system():
    a = _spd(0, n=12, cond=50.0)
    rhs = np.random.default_rng(1).normal(size=12)
    aj = jnp.asarray(a, jnp.float32)
    x = jax.jit(lambda r: tr.conjugate_gradient(lambda v: aj @ v, r, iters=24))(jnp.asarray(rhs))
    np.testing.assert_allclose(np.asarray(x), np.linalg.solve(a, rhs), rtol=1e-3, atol=1e-4)
    # 10 iterations (the code's default) already give a small residual on this system
    x10 = tr.conjugate_gradient(lambda v: aj @ v, jnp.asarray(rhs, jnp.float32), iters=10)
    assert np.linalg.norm(a @ np.asarray(x10) - rhs) < 0.05 * np.linalg.norm(rhs)


def test_conjugate_gradient_zero_rhs_is_finite():
    x = tr.conjugate_gradient(lambda v: 2.0 * v, jnp.zeros(5), iters=10)
    assert np.all(np.isfinite(np.asarray(x))) and np.allclose(np.asarray(x), 0.0)


def test_fisher_vector_product_matches_hessian_plus_damping():
    mean0 = jnp.array([0.3, -0.2, 0.5, 0.1])

    def kl_fn(theta):  # KL(N(mean0, 1) || N(theta[:2], exp(theta[2:])))
        from lyajax.distributions import gaussian_kl

        return gaussian_kl(mean0[:2], mean0[2:], theta[:2], theta[2:])

    v = jnp.array([1.0, -2.0, 0.5, 0.25])
    hv = tr.fisher_vector_product(kl_fn, mean0, 0.1)(v)
    expected = jax.hessian(kl_fn)(mean0) @ v + 0.1 * v
    np.testing.assert_allclose(np.asarray(hv), np.asarray(expected), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    "c, case",
    [(-1.0, tr.CASE_FREE), (-0.05, tr.CASE_PARTIAL), (0.05, tr.CASE_RECOVERY)],
)
def test_cpo_step_matches_independent_qp_solver(problem, c, case):
    h, g, b = problem
    out = _solve(h, g, b, c)
    x = np.asarray(out.step, np.float64)
    assert int(out.case) == case
    # the step satisfies the KL model and the linearised constraint ...
    assert 0.5 * x @ h @ x <= MAX_KL * (1 + 1e-3)
    assert c + b @ x <= 1e-4
    assert float(out.predicted_constraint) == pytest.approx(c + b @ x, abs=1e-5)
    # ... and is the optimum found by an independent solver
    ref = _scipy_qp(h, g, b, c)
    np.testing.assert_allclose(x, ref, rtol=2e-2, atol=2e-3)
    assert g @ x == pytest.approx(g @ ref, rel=1e-3, abs=1e-5)
    if case == tr.CASE_FREE:
        assert float(out.nu) == 0.0
    else:  # the constraint is active at the optimum
        assert float(out.nu) > 0.0
        assert c + b @ x == pytest.approx(0.0, abs=1e-4)


def test_cpo_infeasible_case_takes_the_recovery_step(problem):
    h, g, b = problem
    c = 5.0  # constraint half-space far outside the trust region
    out = _solve(h, g, b, c)
    x = np.asarray(out.step, np.float64)
    assert int(out.case) == tr.CASE_INFEASIBLE
    assert c + b @ x < c  # the constraint decreases
    assert 0.5 * x @ h @ x == pytest.approx(MAX_KL, rel=1e-3)  # as far as the region allows
    # it is the steepest constraint decrease in the H metric: -sqrt(2 delta / s) H^-1 b
    hinv_b = np.linalg.solve(h, b)
    np.testing.assert_allclose(
        x, -np.sqrt(2 * MAX_KL / (b @ hinv_b)) * hinv_b, rtol=1e-3, atol=1e-5
    )
    # no direction in the trust region decreases the constraint more
    ref = minimize(
        lambda y: b @ y,
        np.zeros(N),
        jac=lambda y: b,
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": lambda y: MAX_KL - 0.5 * y @ h @ y}],
    )
    assert b @ x <= b @ ref.x + 1e-4


def test_cpo_zero_constraint_gradient_is_trpo(problem):
    h, g, _ = problem
    out = _solve(h, g, np.zeros(N), -1.0)
    assert int(out.case) == tr.CASE_NO_GRADIENT
    hinv_g = np.linalg.solve(h, g)
    expected = np.sqrt(2 * MAX_KL / (g @ hinv_g)) * hinv_g
    np.testing.assert_allclose(np.asarray(out.step), expected, rtol=1e-3, atol=1e-5)


def _quadratic_eval(h, g, b):
    hj, gj, bj = (jnp.asarray(a, jnp.float32) for a in (h, g, b))

    def evaluate(theta):  # theta_old = 0; exact quadratic KL, linear surrogates
        return 0.5 * theta @ hj @ theta, gj @ theta, bj @ theta

    return evaluate


def test_line_search_rejects_steps_that_violate_kl(problem):
    h, g, b = problem
    evaluate = _quadratic_eval(h, g, b)
    step = _solve(h, g, b, -1.0).step * 2.0  # KL of the full step = 4 max_kl
    res = tr.backtracking_line_search(
        evaluate,
        jnp.zeros(N),
        step,
        MAX_KL,
        jnp.float32(-1.0),
        jnp.int32(tr.CASE_FREE),
        factor=0.8,
        num_steps=15,
    )
    assert bool(res.accepted)
    # 0.8^j * 2 <= 1 first at j = 4 (0.8^3 * 2 = 1.024 violates)
    assert float(res.step_fraction) == pytest.approx(0.8**4, rel=1e-6)
    assert float(res.kl) <= MAX_KL
    np.testing.assert_allclose(np.asarray(res.theta), 0.8**4 * np.asarray(step), rtol=1e-6)


def test_line_search_keeps_old_parameters_when_nothing_passes(problem):
    h, g, b = problem
    evaluate = _quadratic_eval(h, g, b)
    step = _solve(h, g, b, -1.0).step * 100.0  # 0.8^14 * 100 = 4.4 > 1: all candidates fail KL
    res = tr.backtracking_line_search(
        evaluate, jnp.zeros(N), step, MAX_KL, jnp.float32(-1.0), jnp.int32(tr.CASE_FREE)
    )
    assert not bool(res.accepted)
    assert float(res.step_fraction) == 0.0
    np.testing.assert_array_equal(np.asarray(res.theta), np.zeros(N))


def test_line_search_rejects_constraint_increase_during_recovery(problem):
    h, g, b = problem
    evaluate = _quadratic_eval(h, g, b)
    bad = jnp.asarray(np.linalg.solve(h, b), jnp.float32) * 1e-3  # increases b^T x
    res = tr.backtracking_line_search(
        evaluate, jnp.zeros(N), bad, MAX_KL, jnp.float32(0.5), jnp.int32(tr.CASE_INFEASIBLE)
    )
    assert not bool(res.accepted)
    good = -bad
    res = tr.backtracking_line_search(
        evaluate, jnp.zeros(N), good, MAX_KL, jnp.float32(0.5), jnp.int32(tr.CASE_INFEASIBLE)
    )
    assert bool(res.accepted) and float(res.step_fraction) == 1.0
    assert float(res.constraint) < 0.0
