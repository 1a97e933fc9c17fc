"""Trust-region machinery for TRPO/CPO-style policy steps over FLAT parameter vectors.

Pure functions (no jit inside); parameters are flattened by the caller with
``jax.flatten_util.ravel_pytree``. Everything runs for a static number of iterations
(``lax.fori_loop`` / ``vmap``), so it can be vmapped over seeds and hyperparameters.

Contents:

- :func:`conjugate_gradient`: solve ``F x = g`` for a symmetric positive-definite ``F``
  given only products ``v -> F v`` (thesis §2-1-7: "it uses conjugate gradient to solve
  the update").
- :func:`fisher_vector_product`: ``v -> (H + damping I) v`` with ``H`` the Hessian of the
  mean KL at the old parameters (forward-over-reverse, never materialised).
- :func:`cpo_direction`: the closed-form solution of the CPO quadratic program of
  Achiam et al. (2017), thesis eq. (2-39) linearised: feasible cases through the
  Lagrange dual in ``(lam, nu)``, and the infeasible-case recovery step that purely
  decreases the constraint.
- :func:`backtracking_line_search`: shrink the full step by ``factor**j`` and take the
  first ``j`` whose KL, surrogate and constraint checks pass (notes §1.8: factor 0.8,
  15 steps).

Sign convention (used throughout): the problem solved at each iteration is::

    maximise_x   g^T x
    subject to   c + b^T x <= 0            (linearised constraint)
                 1/2 x^T H x <= max_kl      (quadratic model of the mean KL)

``g`` is the gradient of the surrogate to INCREASE, ``b`` the gradient of the constraint
function and ``c`` its value at the old parameters (``c <= 0`` means the old policy is
feasible). The new parameters are ``theta + t * x`` for the accepted line-search ``t``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

EPS = 1e-8  # guards the divisions of the dual solution (same role as EPS in Achiam's code)

# optimisation cases (Achiam et al. 2017 §6.1 / appendix 10.2; numbering as in their code)
CASE_INFEASIBLE = 0  # whole trust region infeasible: recovery step, purely decrease c
CASE_RECOVERY = 1  # old policy infeasible but the feasible set meets the trust region
CASE_PARTIAL = 2  # old policy feasible, constraint boundary cuts the trust region
CASE_FREE = 3  # whole trust region feasible: plain TRPO step
CASE_NO_GRADIENT = 4  # constraint gradient ~ 0 and feasible: plain TRPO step


def conjugate_gradient(
    matvec: Callable[[jax.Array], jax.Array],
    rhs: jax.Array,
    iters: int = 10,
    residual_tol: float = 1e-10,
) -> jax.Array:
    """Approximately solve ``A x = rhs`` by conjugate gradient (Hestenes-Stiefel).

    Runs exactly ``iters`` iterations (static, scan-friendly); once the squared residual
    falls below ``residual_tol`` the remaining iterations leave ``x`` unchanged, so no
    division by a vanishing ``p^T A p`` can produce NaN.

    Args:
        matvec: ``v -> A v`` for ``[n]`` vectors; ``A`` symmetric positive definite.
        rhs: ``[n]`` right-hand side.
        iters: number of iterations (notes §1.8: 10).
        residual_tol: stop threshold on ``r^T r``.

    Returns:
        ``[n]`` approximate solution (``x_0 = 0``).
    """
    rhs = jnp.asarray(rhs, jnp.float32)

    def body(_, carry):
        x, r, p, rr = carry
        active = rr > residual_tol
        ap = matvec(p)
        pap = jnp.vdot(p, ap)
        alpha = jnp.where(active, rr / jnp.where(active, pap, 1.0), 0.0)
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = jnp.vdot(r, r)
        beta = jnp.where(active, rr_new / jnp.where(active, rr, 1.0), 0.0)
        p = jnp.where(active, r + beta * p, p)
        return x, r, p, jnp.where(active, rr_new, rr)

    init = (jnp.zeros_like(rhs), rhs, rhs, jnp.vdot(rhs, rhs))
    x, _, _, _ = jax.lax.fori_loop(0, iters, body, init)
    return x


def fisher_vector_product(
    kl_fn: Callable[[jax.Array], jax.Array], theta: jax.Array, damping: jax.Array | float
) -> Callable[[jax.Array], jax.Array]:
    """Return ``v -> (H + damping I) v`` with ``H = d^2 kl_fn / d theta^2`` at ``theta``.

    ``kl_fn(theta')`` must be the mean KL between the (fixed, stop-gradient) old policy
    and the policy at ``theta'``; its Hessian at ``theta' = theta_old`` is the Fisher
    information matrix (Achiam et al. 2017 eq. 12, thesis §2-1-7 TRPO).

    Args:
        kl_fn: ``[n] -> []`` mean KL.
        theta: ``[n]`` point of linearisation (the old parameters).
        damping: Tikhonov damping added to ``H`` (notes §1.8: the code uses 1e-5).
    """
    grad_kl = jax.grad(kl_fn)

    def fvp(v: jax.Array) -> jax.Array:
        return jax.jvp(grad_kl, (theta,), (v,))[1] + damping * v

    return fvp


class CPOStep(NamedTuple):
    """Solution of the CPO quadratic program.

    Attributes:
        step: ``[n]`` full step ``x`` (before the line search).
        lam: ``[]`` dual variable of the KL constraint (``lambda*``).
        nu: ``[]`` dual variable of the linear constraint (the Lagrange multiplier
            reported as ``train/lagrange_multiplier``).
        case: ``[]`` int32, one of the ``CASE_*`` constants.
        predicted_constraint: ``[]`` ``c + b^T x`` of the full step.
    """

    step: jax.Array
    lam: jax.Array
    nu: jax.Array
    case: jax.Array
    predicted_constraint: jax.Array


def _dual_feasible(q, r, s, c, max_kl):
    """``(lam, nu)`` of the dual when the problem is feasible (Achiam et al. 2017, App. 10.2).

    Dual: ``max_{lam,nu>=0} -(q - 2 nu r + nu^2 s)/(2 lam) + nu c - lam max_kl`` with
    ``q = g^T H^-1 g``, ``r = g^T H^-1 b``, ``s = b^T H^-1 b``. For fixed ``lam`` the
    optimal ``nu = (lam c + r)_+ / s``; on the piece where it is positive the dual is
    ``f_a = -(A/lam + B lam)/2 + r c / s`` with ``A = q - r^2/s``, ``B = 2 max_kl - c^2/s``,
    elsewhere ``f_b = -(q/lam + 2 max_kl lam)/2``; maximise each on its interval and take
    the better.
    """
    a_coef = jnp.maximum(q - r * r / (s + EPS), 0.0)
    b_coef = 2.0 * max_kl - c * c / (s + EPS)
    # the lam where nu switches on: lam c + r = 0
    edge = -r / jnp.where(jnp.abs(c) > EPS, c, EPS)
    # c < 0: nu > 0 for lam in [0, edge); c >= 0: for lam in (edge, inf)
    la_lo, la_hi = jnp.where(c < 0, 0.0, edge), jnp.where(c < 0, edge, jnp.inf)
    lb_lo, lb_hi = jnp.where(c < 0, edge, 0.0), jnp.where(c < 0, jnp.inf, edge)

    def proj(x, lo, hi):
        return jnp.maximum(jnp.maximum(lo, 0.0), jnp.minimum(hi, x))

    lam_a = proj(jnp.sqrt(a_coef / jnp.maximum(b_coef, EPS)), la_lo, la_hi)
    lam_b = proj(jnp.sqrt(q / (2.0 * max_kl)), lb_lo, lb_hi)
    f_a = -0.5 * (a_coef / (lam_a + EPS) + b_coef * lam_a) + r * c / (s + EPS)
    f_b = -0.5 * (q / (lam_b + EPS) + 2.0 * max_kl * lam_b)
    # an empty interval projects to a bound where the dual is worse; lam = 0 is never optimal
    f_a = jnp.where(lam_a > 0, f_a, -jnp.inf)
    f_b = jnp.where(lam_b > 0, f_b, -jnp.inf)
    lam = jnp.where(f_a >= f_b, lam_a, lam_b)
    nu = jnp.maximum(lam * c + r, 0.0) / (s + EPS)
    return lam, nu


def cpo_direction(
    g: jax.Array,
    b: jax.Array,
    c: jax.Array,
    fvp: Callable[[jax.Array], jax.Array],
    max_kl: jax.Array | float,
    cg_iters: int = 10,
) -> CPOStep:
    """Solve the linearised CPO problem (thesis eq. 2-39; Achiam et al. 2017 Thm. 2).

    ``maximise g^T x  s.t.  c + b^T x <= 0,  1/2 x^T H x <= max_kl``, with ``H^-1 g`` and
    ``H^-1 b`` from :func:`conjugate_gradient`. Feasible cases: ``x = (H^-1 g - nu H^-1 b)
    / lam`` from the dual (:func:`_dual_feasible`); if the whole trust region is feasible
    (``c < 0`` and ``c^2/s > 2 max_kl``) or ``b ~ 0`` this is the TRPO step
    ``sqrt(2 max_kl / q) H^-1 g``. Infeasible case (``c >= 0`` and the constraint's
    half-space misses the trust region): the recovery step ``x = -sqrt(2 max_kl / s) H^-1 b``
    that decreases the constraint as fast as the trust region allows.

    Args:
        g: ``[n]`` surrogate gradient (to increase).
        b: ``[n]`` constraint gradient.
        c: ``[]`` constraint value at the old parameters (``<= 0`` feasible).
        fvp: ``v -> (H + damping) v`` (:func:`fisher_vector_product`).
        max_kl: ``[]`` KL bound delta (notes §1.8: 0.01).
        cg_iters: conjugate-gradient iterations (notes §1.8: 10).

    Returns:
        :class:`CPOStep`.
    """
    c = jnp.asarray(c, jnp.float32)
    max_kl = jnp.asarray(max_kl, jnp.float32)
    v = conjugate_gradient(fvp, g, cg_iters)  # H^-1 g
    w = conjugate_gradient(fvp, b, cg_iters)  # H^-1 b
    hv = fvp(v)
    q = jnp.maximum(jnp.vdot(v, hv), EPS)
    r = jnp.vdot(w, hv)
    s = jnp.maximum(jnp.vdot(w, fvp(w)), 0.0)
    b_coef = 2.0 * max_kl - c * c / (s + EPS)
    no_grad = (jnp.vdot(b, b) <= 1e-8) & (c < 0)
    case = jnp.where(
        c < 0,
        jnp.where(b_coef < 0, CASE_FREE, CASE_PARTIAL),
        jnp.where(b_coef >= 0, CASE_RECOVERY, CASE_INFEASIBLE),
    )
    case = jnp.where(no_grad, CASE_NO_GRADIENT, case).astype(jnp.int32)
    lam_f, nu_f = _dual_feasible(q, r, s, c, max_kl)
    trpo = case >= CASE_FREE
    lam = jnp.where(trpo, jnp.sqrt(q / (2.0 * max_kl)), lam_f)
    nu = jnp.where(trpo, 0.0, nu_f)
    nu_rec = jnp.sqrt(2.0 * max_kl / (s + EPS))
    step = jnp.where(
        case == CASE_INFEASIBLE,
        -nu_rec * w,
        (v - nu * w) / (lam + EPS),
    )
    lam = jnp.where(case == CASE_INFEASIBLE, 0.0, lam)
    nu = jnp.where(case == CASE_INFEASIBLE, nu_rec, nu)
    return CPOStep(step, lam, nu, case, c + jnp.vdot(b, step))


class LineSearchResult(NamedTuple):
    """Outcome of :func:`backtracking_line_search`.

    Attributes:
        theta: ``[n]`` accepted parameters (the old ones if nothing was accepted).
        accepted: ``[]`` bool.
        step_fraction: ``[]`` accepted ``factor**j`` (0 if nothing accepted).
        kl: ``[]`` mean KL at the accepted parameters.
        surrogate: ``[]`` surrogate at the accepted parameters.
        constraint: ``[]`` constraint surrogate at the accepted parameters.
    """

    theta: jax.Array
    accepted: jax.Array
    step_fraction: jax.Array
    kl: jax.Array
    surrogate: jax.Array
    constraint: jax.Array


def backtracking_line_search(
    evaluate: Callable[[jax.Array], tuple[jax.Array, jax.Array, jax.Array]],
    theta: jax.Array,
    step: jax.Array,
    max_kl: jax.Array | float,
    c: jax.Array,
    case: jax.Array,
    factor: float = 0.8,
    num_steps: int = 15,
) -> LineSearchResult:
    """Backtrack ``theta + factor**j * step``, ``j = 0..num_steps-1`` (notes §1.8).

    A candidate is accepted when (as Achiam et al.'s CPO code, Ray et al. 2019):
    the exact mean KL is at most ``max_kl``; if the old policy was feasible
    (``case >= CASE_PARTIAL``) the surrogate did not decrease; and the constraint
    surrogate grew by at most ``max(-c, 0)`` (i.e. the linearised constraint
    ``c + change <= 0`` holds when feasible, and the constraint does not increase
    during recovery). The first accepted ``j`` wins; all candidates are evaluated in
    parallel (``vmap``), so there is no sequential loop.

    Args:
        evaluate: ``theta' -> (kl, surrogate, constraint)``, scalars, where ``surrogate``
            and ``constraint`` are the objective to increase and the constraint function
            (the same ones whose gradients gave ``g`` and ``b``).
        theta: ``[n]`` old parameters.
        step: ``[n]`` full step.
        max_kl: KL bound.
        c: constraint value at ``theta`` (as given to :func:`cpo_direction`).
        case: optimisation case from :func:`cpo_direction`.
        factor: backtracking factor in (0, 1).
        num_steps: number of candidates.

    Returns:
        :class:`LineSearchResult`.
    """
    kl0, surr_old, cons_old = evaluate(theta)
    fractions = factor ** jnp.arange(num_steps, dtype=jnp.float32)
    kls, surrs, conss = jax.vmap(lambda t: evaluate(theta + t * step))(fractions)
    ok = jnp.isfinite(kls) & jnp.isfinite(surrs) & jnp.isfinite(conss)
    ok &= kls <= max_kl
    ok &= jnp.where(case >= CASE_PARTIAL, surrs >= surr_old, True)
    ok &= conss - cons_old <= jnp.maximum(-c, 0.0)
    accepted = jnp.any(ok)
    j = jnp.argmax(ok)  # first True
    frac = jnp.where(accepted, fractions[j], 0.0)
    return LineSearchResult(
        theta=theta + frac * step,
        accepted=accepted,
        step_fraction=frac,
        kl=jnp.where(accepted, kls[j], kl0),
        surrogate=jnp.where(accepted, surrs[j], surr_old),
        constraint=jnp.where(accepted, conss[j], cons_old),
    )
