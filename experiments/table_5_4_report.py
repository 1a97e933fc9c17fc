"""Summary of the Table 5-4 experiment: JSON, markdown tables and the death-rate curves.

Reads each variant's ``eval/<protocol>_episodes.npz`` (every episode's record) and
``metrics.csv``, scores each episode at the run env's own threshold and at 20 deg (peak
|theta| over the episode, observation index 2), and writes
``<results>/<stem>.json``, ``<stem>.md`` and ``<stem>.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from lyajax import runs
from lyajax.evaluation import summary

THETA_20 = math.radians(20.0)
THESIS = {  # thesis Table 5-4, death rate in % (500 episodes each)
    "lac": {80: 0.0, 85: 0.0, 90: 0.0, 95: 5.8, 100: 27.6},
    "sac": {80: 1.2, 85: 3.2, 90: 25.2, 95: 40.6, 100: 62.8},
}
TRAINING = (
    "eval/cost",
    "eval/length",
    "train/lagrange_multiplier",
    "train/lyapunov_delta",
    "train/alpha",
)


def _rates(dead: np.ndarray) -> dict:
    """``dead`` ``[S, E]`` (0/1) -> mean, per-seed values, seed and pooled 95 % intervals."""
    per_seed = dead.mean(axis=1)
    return {
        "mean": float(dead.mean()),
        "per_seed": [float(v) for v in per_seed],
        "sd_seeds": float(per_seed.std(ddof=1)) if len(per_seed) > 1 else 0.0,
        "ci95_seeds": [min(max(v, 0.0), 1.0) for v in summary.t_interval(per_seed)],
        "ci95_pooled": summary.wilson(float(dead.sum()), int(dead.size)),
    }


def protocol_rows(run_dir: Path, ev: str) -> dict | None:
    """``force -> {death_env, death_20deg, cost, length}`` of one evaluation, or None."""
    path = run_dir / "eval" / f"{ev}_episodes.npz"
    if not path.is_file():
        return None
    meta = json.loads((run_dir / "eval" / f"{ev}.json").read_text())
    with np.load(path) as z:
        term, peak, cost, length = z["terminated"], z["peak_obs"], z["cost"], z["length"]
    out = {}
    for c, cond in enumerate(meta["conditions"]):
        dead20 = np.maximum(term[c], peak[c, ..., 2] > THETA_20).astype(np.float64)
        out[f"{cond['values']['impulse']:g}"] = {
            "death_env": _rates(term[c].astype(np.float64)),
            "death_20deg": _rates(dead20),
            "cost": float(cost[c].mean()),
            "length": float(length[c].mean()),
            "episodes": int(term[c].size),
        }
    return {
        "rows": out,
        "timing": meta["timing"],
        "policy": meta["policy"],
        "device": meta["versions"]["device"],
        "seeds": meta["conditions"][0]["seeds"],
    }


def training_rows(run_dir: Path, config: dict) -> dict:
    """Final and run-mean training metrics, and how often lambda sat at its upper clip."""
    table = runs.read_metrics(run_dir / runs.METRICS)
    upper = config.get("config", {}).get("agent", {}).get("lagrange_max", 1.0)
    last = table["env_steps"] == table["env_steps"].max()
    out = {
        n: {"final": float(table[n][last].mean()), "run_mean": float(table[n].mean())}
        for n in TRAINING
        if n in table
    }
    if "train/lagrange_multiplier" in table:
        lam = table["train/lagrange_multiplier"]
        out["lambda_at_upper_clip"] = float((lam >= 0.999 * upper).mean())
    return out


def base_variant(name: str, variants: dict) -> str:
    """``"lac-3e5.rerun1"`` -> ``"lac-3e5"``: the variant a rerun repeats; a variant's own
    name (which may hold a dot, ``lac-alpha3-0.5``) is itself."""
    return name if name in variants else name.rsplit(".", 1)[0]


def collect(root: Path, variants: dict) -> dict:
    """Everything the experiment has produced so far under ``root``.

    A directory ``<variant>.<tag>`` beside ``<variant>`` (e.g. ``lac-3e5.rerun1``) is a
    repetition of the same command (same seeds) and is collected as its own entry.
    """
    out = {}
    dirs = {n: root / n for n in variants}
    for extra in sorted(root.glob("*.*")) if root.is_dir() else []:
        if extra.name not in variants and base_variant(extra.name, variants) in variants:
            dirs[extra.name] = extra
    for name, run_dir in dirs.items():
        algo, env, sets, steps, what = variants[base_variant(name, variants)]
        if not (run_dir / runs.METRICS).is_file():
            continue
        config = runs.read_config(run_dir)
        evals = {ev: protocol_rows(run_dir, ev) for ev in ("thesis", "lacpaper", "oneseed")}
        out[name] = {
            "algo": algo,
            "env": env,
            "sets": list(sets),
            "steps": steps,
            "what": what,
            "seeds": config["seeds"],
            "versions": config.get("versions", {}),
            "training": training_rows(run_dir, config),
            "protocols": {k: v for k, v in evals.items() if v},
        }
    return out


def _pct(r: dict | None, key: str) -> str:
    if r is None:
        return "–"
    d = r[key]
    lo, hi = (100 * v for v in d["ci95_seeds"])
    return f"{100 * d['mean']:.1f} [{lo:.1f}, {hi:.1f}]"


def markdown(data: dict) -> str:
    """The two tables: thesis vs ours, and the investigation variants."""
    lines = [
        "Death rate in % (mean over seeds [95 % CI across seeds]); impulse at step 100.",
        "",
        "| F (N) | thesis LAC | ours LAC 40° | ours LAC 20° | thesis SAC | ours SAC 40° "
        "| ours SAC 20° |",
        "|---|---|---|---|---|---|---|",
    ]
    rows = {
        a: data.get(a, {}).get("protocols", {}).get("thesis", {}).get("rows", {})
        for a in ("lac", "sac")
    }
    for f in sorted({float(k) for r in rows.values() for k in r}):
        k = f"{f:g}"
        cells = []
        for a in ("lac", "sac"):
            th = THESIS[a].get(int(f))
            r = rows[a].get(k)
            cells += [
                "–" if th is None else f"{th:.1f}",
                _pct(r, "death_env"),
                _pct(r, "death_20deg"),
            ]
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Variants (thesis protocol; death at the run env's threshold / at 20°):",
        "",
        "| variant | what | F=100 | F=120 | F=150 | F=200 | final eval cost | λ mean | λ at clip |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, v in data.items():
        r = v["protocols"].get("thesis", {}).get("rows", {})
        cells = [
            f"{_pct(r.get(f), 'death_env').split(' ')[0]} / "
            f"{_pct(r.get(f), 'death_20deg').split(' ')[0]}"
            for f in ("100", "120", "150", "200")
        ]
        t = v["training"]
        lam = t.get("train/lagrange_multiplier", {}).get("run_mean")
        clip = t.get("lambda_at_upper_clip")
        cost = t.get("eval/cost", {}).get("final", math.nan)
        policy = v["protocols"].get("thesis", {}).get("policy", "")
        what = v["what"] + ("" if policy in ("", runs.PARAMS) else f" (stopped: {policy})")
        lines.append(
            f"| {name} | {what} | "
            + " | ".join(cells)
            + f" | {cost:.1f} | "
            + ("–" if lam is None else f"{lam:.3f}")
            + " | "
            + ("–" if clip is None else f"{100 * clip:.0f} %")
            + " |"
        )
    for ev, title in (
        ("lacpaper", "impulse at step 200 (LAC paper code), 50 episodes x 10 seeds"),
        ("oneseed", "impulse at step 100, 500 episodes of seed 0 (thesis-era code)"),
    ):
        lines += [
            "",
            f"Death rate in %, {title}; env threshold / 20°:",
            "",
            "| variant | " + " | ".join(f"F={f}" for f in SHOWN) + " |",
            "|---|" + "---|" * len(SHOWN),
        ]
        for name, v in data.items():
            r = v["protocols"].get(ev, {}).get("rows")
            if r:
                lines.append(f"| {name} | " + " | ".join(_pair(r.get(f)) for f in SHOWN) + " |")
    lines += [
        "",
        "Cards: "
        + ", ".join(
            f"{n}: {v['protocols'].get('thesis', {}).get('device', '?')}" for n, v in data.items()
        ),
    ]
    return "\n".join(lines) + "\n"


SHOWN = ("80", "100", "110", "120", "130", "140", "150")


def _pair(r: dict | None) -> str:
    if r is None:
        return "–"
    return f"{100 * r['death_env']['mean']:.1f} / {100 * r['death_20deg']['mean']:.1f}"


def plot(data: dict, path: Path) -> None:
    """Death rate vs F: thesis protocol at 40° and 20°, LAC paper protocol at 40°."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = ("lac", "sac", "lac-code", "sac-code")
    panels = [
        ("thesis", "death_env", "impulse at step 100, env threshold", pairs),
        (
            "thesis",
            "death_20deg",
            "impulse at step 100, 20° threshold",
            ("lac", "sac", "lac-20deg", "sac-20deg"),
        ),
        ("lacpaper", "death_env", "impulse at step 200, env threshold", pairs),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharey=True)
    for ax, (ev, key, title, names) in zip(axes, panels):
        for name in names:
            r = data.get(name, {}).get("protocols", {}).get(ev)
            if not r:
                continue
            fs = sorted(r["rows"], key=float)
            x = [float(f) for f in fs]
            m = [100 * r["rows"][f][key]["mean"] for f in fs]
            lo = [100 * r["rows"][f][key]["ci95_seeds"][0] for f in fs]
            hi = [100 * r["rows"][f][key]["ci95_seeds"][1] for f in fs]
            (line,) = ax.plot(
                x, m, marker="o", ms=3, label=name, ls="-" if "-" not in name else "--"
            )
            ax.fill_between(
                x, np.clip(lo, 0, 100), np.clip(hi, 0, 100), alpha=0.15, color=line.get_color()
            )
        if ev == "thesis":
            for a, style in (("lac", "k^"), ("sac", "rv")):
                th = THESIS[a]
                ax.plot(list(th), list(th.values()), style, label=f"thesis {a.upper()}")
        ax.set_title(title)
        ax.set_xlabel("impulse F (N)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("death rate (%), mean ± 95 % CI over seeds")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(root: Path, results: Path, stem: str, variants: dict) -> list[Path]:
    """Collect, then write ``<stem>.json``, ``.md`` and ``.png`` under ``results``.

    A variant that is in an existing ``<stem>.json`` but has no run directory under
    ``root`` keeps its entry there, so a call that trains only some variants (e.g. on
    another machine, whose run directories are not here) adds to the table instead of
    replacing it; a variant found under ``root`` replaces its old entry.
    """
    data = collect(root, variants)
    results.mkdir(parents=True, exist_ok=True)
    paths = [results / f"{stem}.json", results / f"{stem}.md", results / f"{stem}.png"]
    if paths[0].is_file():
        old = json.loads(paths[0].read_text()).get("variants", {})
        data = {n: old[n] for n in old if n not in data} | data
        order = {n: i for i, n in enumerate(variants)}
        rank = {n: order.get(base_variant(n, variants), len(order)) for n in data}
        data = dict(sorted(data.items(), key=lambda kv: rank[kv[0]]))
    runs.write_json(paths[0], {"thesis_table_5_4": THESIS, "variants": data})
    runs.atomic_write(paths[1], lambda f: f.write(markdown(data).encode()))
    plot(data, paths[2])
    return paths
