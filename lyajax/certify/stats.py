"""Host-side statistics of the decrease condition on sampled transitions (numpy).

For one seed's transitions (already restricted to the steps taken before each episode's
end), with ``dL = L(s') - L(s)``, the signal ``c`` (task cost for MSS, safety cost for UUB)
and the trained ``alpha3``:

- the set checked: every transition (MSS, Theorem 1) or the edge set Delta = {c > eta}
  (UUB, Theorem 3; the edge buffer of the off-policy loop uses eta = 0);
- violation rate: share of transitions with ``dL + alpha3 c > 0`` (the per-state condition
  A-2) and the residual's distribution;
- the sample form of A-4 / A-9: ``mean(dL) + alpha3 mean(c) <= 0``;
- alpha3 margins, the largest alpha3 >= ... for which the condition holds on the samples:
  in expectation ``-mean(dL) / mean(c)``; per state ``min_{c > 0} (-dL / c)``, undefined
  (None) when a transition with ``c = 0`` already has ``dL > 0``; a negative margin means
  that not even alpha3 = 0 holds; ``"unbounded"`` when every alpha3 holds (no cost at all
  and L never rising);
- alpha1 = min L/c and alpha2 = max L/c over transitions with ``c > c_min`` (eq. A-3 /
  A-8 on the samples);
- MSS only: the bound A-7 ``J_c <= alpha2 (1 - gamma) / (alpha1 gamma (1 + alpha3 - gamma))
  E c(s0)`` with c(s0) the cost of each episode's first transition, beside the measured
  discounted cost ``sum_t gamma^t c_t``;
- N-step-sum critics: :func:`horizon_sum_check` (the exact sum's margin from the costs alone).
"""

from __future__ import annotations

import numpy as np

QUANTILES = (0.0, 0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99, 1.0)


def _f(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def margins(d_l: np.ndarray, c: np.ndarray) -> dict:
    """``alpha3`` margins in expectation and per state (module docstring)."""
    mean_c, mean_dl = float(np.mean(c)), float(np.mean(d_l))
    if mean_c > 0:
        expectation = -mean_dl / mean_c
    else:
        expectation = np.inf if mean_dl <= 0 else None
    zero = c <= 0
    if np.any(d_l[zero] > 0):
        pointwise = None
    elif np.any(~zero):
        pointwise = float(np.min(-d_l[~zero] / c[~zero]))
    else:
        pointwise = np.inf
    show = lambda m: None if m is None else ("unbounded" if np.isposinf(m) else float(m))
    return {
        "alpha3_margin_expectation": show(expectation),
        "alpha3_margin_pointwise": show(pointwise),
    }


def class_k_constants(lyap: np.ndarray, c: np.ndarray, c_min: float) -> dict:
    """alpha1 = min L/c, alpha2 = max L/c over samples with ``c > c_min``."""
    keep = c > c_min
    if not np.any(keep):
        return {"alpha1": None, "alpha2": None, "alpha_samples": 0}
    ratio = lyap[keep] / c[keep]
    return {
        "alpha1": _f(ratio.min()),
        "alpha2": _f(ratio.max()),
        "alpha_samples": int(keep.sum()),
    }


def bound_a7(alpha1, alpha2, alpha3: float, gamma: float, mean_c0: float) -> float | None:
    """Thesis eq. (A-7); None unless ``alpha1 > 0`` and ``alpha2`` is finite."""
    if alpha1 is None or alpha2 is None or alpha1 <= 0 or gamma <= 0:
        return None
    return _f(alpha2 * (1 - gamma) / (alpha1 * gamma * (1 + alpha3 - gamma)) * mean_c0)


def seed_statistics(
    mode: str,
    lyap: np.ndarray,
    lyap_next: np.ndarray,
    signal: np.ndarray,
    residual: np.ndarray,
    alive: np.ndarray,
    *,
    alpha3: float,
    gamma: float,
    eta: float = 0.0,
    c_min: float = 1e-6,
    bins: int = 30,
) -> dict:
    """Everything the certificate reports for one seed.

    Args:
        mode: ``"mss"`` or ``"uub"``.
        lyap, lyap_next, signal, residual, alive: ``[E, T]`` per-step arrays.
        alpha3, gamma: the agent's.
        eta: UUB edge threshold: the checked set is ``signal > eta``.
        c_min: smallest signal entering alpha1/alpha2.
        bins: histogram bins of the residual.

    Raises:
        ValueError: non-finite L or residual on a visited transition.
    """
    alive = alive.astype(bool)
    for name, x in (("L(s)", lyap), ("L(s')", lyap_next), ("residual", residual)):
        if not np.all(np.isfinite(x[alive])):
            raise ValueError(
                f"{name} is not finite on {int((~np.isfinite(x[alive])).sum())} "
                "visited transitions (NaN/inf in the Lyapunov critic)"
            )
    checked = alive & (signal > eta) if mode == "uub" else alive
    n = int(checked.sum())
    out: dict = {"transitions": int(alive.sum()), "checked": n}
    first = signal[:, 0]
    discount = gamma ** np.arange(signal.shape[1])
    out["discounted_cost"] = float(np.mean(np.sum(signal * alive * discount, axis=1)))
    out["mean_first_cost"] = float(np.mean(first))
    out["episode_length_mean"] = float(np.mean(alive.sum(1)))
    out["episode_cost_mean"] = float(np.mean(np.sum(signal * alive, axis=1)))
    if n == 0:
        out["note"] = "no transition in the checked set (UUB: the policy never left the safe set)"
        return out
    res, d_l, c = residual[checked], (lyap_next - lyap)[checked], signal[checked]
    counts, edges = np.histogram(res, bins=bins)
    out |= {
        "violation_rate": float(np.mean(res > 0)),
        "violations": int(np.sum(res > 0)),
        "mean_residual": float(np.mean(res)),
        "holds_in_expectation": bool(np.mean(d_l) + alpha3 * np.mean(c) <= 0),
        "residual_quantiles": {f"{q:g}": float(np.quantile(res, q)) for q in QUANTILES},
        "residual_histogram": {"edges": edges.tolist(), "counts": counts.tolist()},
        **margins(d_l, c),
        **class_k_constants(lyap[checked], c, c_min),
    }
    if mode == "mss":
        out["bound_a7"] = bound_a7(
            out["alpha1"], out["alpha2"], alpha3, gamma, float(np.mean(first))
        )
        out["bound_premise_holds"] = out["holds_in_expectation"]
    return out


def horizon_sum_check(
    lyap: np.ndarray, signal: np.ndarray, alive: np.ndarray, n: int, alpha3: float
) -> dict | None:
    """How an N-step-sum critic (LAC ``lyapunov=horizon``) compares with its exact target.

    For ``L(s_t) = c_t + ... + c_{t+N-1}`` exactly, ``L(s_{t+1}) - L(s_t) + alpha3 c_t =
    c_{t+N} - (1 - alpha3) c_t``, so the decrease condition holds in expectation only if
    ``E c_{t+N} <= (1 - alpha3) E c_t``: the cost must shrink by ``1 - alpha3`` every N
    steps. Its alpha3 margin in expectation is ``1 - E c_{t+N} / E c_t``, a property of the
    closed loop alone. Computed on the steps t whose step t+N is still in the episode.

    Args:
        lyap, signal, alive: ``[E, T]`` per-step arrays (L(s_t), c_t, step taken).
        n: the horizon N.
        alpha3: the agent's.

    Returns:
        ``horizon``, ``fit_corr`` (Pearson, trained L vs the exact sum), ``fit_mean_ratio``
        (mean L / mean exact sum), ``exact_sum_margin_expectation`` and whether the exact
        sum would meet the condition at ``alpha3``; None if no episode is longer than N
        steps.
    """
    alive = alive.astype(bool)
    t_len = signal.shape[1]
    if n < 1 or t_len <= n:
        return None
    c = np.where(alive, signal, 0.0).astype(np.float64)
    full = alive[:, n:]  # step t + n taken, hence every step t..t+n
    if not np.any(full):
        return None
    exact = sum(c[:, k : t_len - n + k] for k in range(n))[full]
    fitted = lyap[:, : t_len - n][full].astype(np.float64)
    c_t, c_tn = c[:, : t_len - n][full], c[:, n:][full]
    mean_c, mean_exact = float(np.mean(c_t)), float(np.mean(exact))
    margin = _f(1.0 - np.mean(c_tn) / mean_c) if mean_c > 0 else None
    varies = np.std(fitted) > 0 and np.std(exact) > 0
    return {
        "horizon": int(n),
        "samples": int(full.sum()),
        "fit_corr": _f(np.corrcoef(fitted, exact)[0, 1]) if varies else None,
        "fit_mean_ratio": _f(np.mean(fitted) / mean_exact) if mean_exact > 0 else None,
        "exact_sum_margin_expectation": margin,
        "exact_sum_holds_in_expectation": None if margin is None else bool(margin >= alpha3),
    }
