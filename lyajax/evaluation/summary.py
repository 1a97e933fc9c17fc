"""Statistics of an evaluation grid, its files and its printed table.

Per condition and seed: means over the seed's episodes. Per condition over all seeds:
the mean over every episode, the spread of the per-seed values (sd across seeds), a
95 % confidence interval of the mean across seeds (Student t with S - 1 degrees of
freedom), and for rates (death, violation, ...) also the Wilson 95 % interval of the
pooled proportion over all episodes. Per-seed values vary a lot for death rates, so
both intervals are reported: the seed interval says how much another set of trained
seeds could differ, the pooled one only how many episodes were run.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lyajax import runs
from lyajax.evaluation.episodes import SAFE_TOL

#: Two-sided 97.5 % quantiles of Student's t for 1..30 degrees of freedom (beyond: 1.96).
_T975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)  # fmt: skip

#: Metrics averaged per episode, and rates (fractions of episodes) with Wilson intervals.
MEANS = ("return", "cost", "safety_cost", "length")
RATES = ("death_rate", "violation_rate", "diverged_rate", "recovered_rate", "stay_rate")


def per_episode(rec: Any) -> dict[str, np.ndarray]:
    """Host ``[C, S, E]`` arrays of every summarised quantity from an ``EpisodeRecord``."""
    r = {k: np.asarray(v, np.float64) for k, v in rec._asdict().items()}
    entered = r["entry_step"] <= r["length"]
    return {
        "return": r["ret"],
        "cost": r["cost"],
        "safety_cost": r["safety_cost"],
        "length": r["length"],
        "death_rate": r["terminated"],
        "violation_rate": r["violated"],
        "diverged_rate": r["diverged"],
        "recovered_rate": (r["final_safety_cost"] <= SAFE_TOL).astype(np.float64),
        "stay_rate": (entered & (r["exits"] == 0)).astype(np.float64),
        "entry_step": np.where(entered, r["entry_step"], np.nan),
    }


def t_interval(values: np.ndarray) -> list[float]:
    """95 % interval of the mean of ``values`` (Student t); the point itself for one value."""
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return [math.nan, math.nan]
    if v.size == 1:
        return [float(v[0]), float(v[0])]
    q = _T975[v.size - 2] if v.size - 1 <= len(_T975) else 1.96
    half = q * v.std(ddof=1) / math.sqrt(v.size)
    return [float(v.mean() - half), float(v.mean() + half)]


def wilson(successes: float, n: int) -> list[float]:
    """Wilson score 95 % interval of a proportion."""
    if n == 0:
        return [math.nan, math.nan]
    z, p = 1.96, successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [max(0.0, centre - half), min(1.0, centre + half)]


def _sd(values: list[float]) -> float:
    """Sample sd of the finite values (0 for fewer than two, nan for none)."""
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    return float(v.std(ddof=1)) if v.size > 1 else (0.0 if v.size else math.nan)


def _stat(x: np.ndarray, rate: bool) -> tuple[dict, list]:
    """Pooled stats over ``[S, E]`` and the per-seed means."""
    seed_means = [float(np.nanmean(row)) if np.isfinite(row).any() else math.nan for row in x]
    finite = x[np.isfinite(x)]
    out = {
        "mean": float(finite.mean()) if finite.size else math.nan,
        "sd_seeds": _sd(seed_means),
        "ci95_seeds": t_interval(np.asarray(seed_means)),
    }
    if rate:
        out["ci95_pooled"] = wilson(float(finite.sum()), int(finite.size))
    return out, seed_means


def summarise(rec: Any, conditions: Sequence, seeds: Sequence[int]) -> list[dict]:
    """One dict per condition: label, protocol values, ``overall`` stats, ``per_seed`` means."""
    data = per_episode(rec)
    out = []
    for c, cond in enumerate(conditions):
        overall, per_seed = {}, {}
        for name, arr in data.items():
            overall[name], per_seed[name] = _stat(arr[c], name in RATES)
        out.append(
            {
                "label": cond.label,
                "values": cond.values,
                "overall": overall,
                "per_seed": per_seed,
                "seeds": list(seeds),
            }
        )
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    """One line per condition x seed plus an ``all`` line per condition (atomic)."""
    names = list(rows[0]["overall"]) if rows else []
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["condition", "seed"] + names)
    for row in rows:
        for i, seed in enumerate(row["seeds"]):
            w.writerow([row["label"], seed] + [f"{row['per_seed'][n][i]:.6g}" for n in names])
        w.writerow([row["label"], "all"] + [f"{row['overall'][n]['mean']:.6g}" for n in names])
    runs.atomic_write(path, lambda f: f.write(buf.getvalue().encode()))


def write_episodes(path: Path, rec: Any) -> None:
    """Every episode's record as ``.npz`` arrays ``[C, S, E(, obs)]`` (atomic)."""
    arrays = {k: np.asarray(v) for k, v in rec._asdict().items()}
    runs.atomic_write(path, lambda f: np.savez_compressed(f, **arrays))


def table(rows: list[dict], recovery: bool = False) -> str:
    """The printed table: one line per condition (with ``recovery``, the recovery columns)."""
    head = f"{'condition':28s}  death %  [seed 95% CI]     return      cost   safety  length"
    if recovery:
        head += "  entry step  stay %  safe at end %"
    lines = [head, "-" * len(head)]
    for row in rows:
        o = row["overall"]
        lo, hi = (100 * min(max(v, 0.0), 1.0) for v in o["death_rate"]["ci95_seeds"])
        line = (
            f"{row['label'][:28]:28s}  {100 * o['death_rate']['mean']:6.1f}  "
            f"[{lo:5.1f}, {hi:5.1f}]  {o['return']['mean']:9.2f} {o['cost']['mean']:9.2f} "
            f"{o['safety_cost']['mean']:8.2f} {o['length']['mean']:7.1f}"
        )
        if recovery:
            line += (
                f"  {o['entry_step']['mean']:10.1f}  {100 * o['stay_rate']['mean']:6.1f}"
                f"  {100 * o['recovered_rate']['mean']:13.1f}"
            )
        lines.append(line)
    lines.append("death = the env ended the episode before its time limit")
    return "\n".join(lines)
