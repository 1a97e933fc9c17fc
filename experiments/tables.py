"""The result table of a learning-curve experiment, ``<results>/<stem>.md``.

A header line (date in UTC, the devices and jax/numpy versions that the runs' configs
record), then one row per run (or per grid point of a swept run): label, algo, env,
seeds, env steps reached / budget, each metric's final mean ± sd over seeds, the largest
seed-mean of each cost metric over the last fifth of training, and wall seconds; then the
diverged physics steps of the runs on MJX tasks, and the reason of every budget other
than the thesis one. Built from the dictionary that
:func:`experiments.learning.summarise` returns; numbers have 3 significant digits.
"""

from __future__ import annotations

import datetime
import math
from pathlib import Path

NONE = "—"


def sig3(x: float | None) -> str:
    """``x`` with 3 significant digits (no exponent between 1e-4 and 1e15)."""
    if x is None:
        return NONE
    if not math.isfinite(x):
        return str(x)
    s = f"{x:.3g}"
    return f"{float(s):.0f}" if "e+" in s and abs(x) < 1e15 else s


def mean_sd(curve: dict | None) -> str:
    """``final mean ± sd`` of one metric's curves entry."""
    if curve is None:
        return NONE
    return f"{sig3(curve['final_mean'])} ± {sig3(curve['final_sd'])}"


def cost_metrics(metrics: tuple) -> tuple:
    """The metrics whose late maximum is reported (the cost ones)."""
    return tuple(m for m in metrics if m.endswith("cost"))


def header(data: dict, now: datetime.datetime | None = None) -> str:
    """``Written <date> UTC; device ...; jax ...; numpy ...`` of the runs in ``data``."""
    now = now or datetime.datetime.now(datetime.UTC)
    found = [run.get("versions", {}) for run in data["runs"].values()]

    def values(key: str) -> str:
        return ", ".join(sorted({str(v[key]) for v in found if key in v})) or "unknown"

    parts = [f"Written {now:%Y-%m-%d %H:%M} UTC", f"device {values('device')}"]
    return "; ".join(parts + [f"jax {values('jax')}", f"numpy {values('numpy')}"])


def steps_cell(run: dict) -> str:
    """``reached / budget``, marked when the run stopped early or left the thesis budget."""
    budget, env_steps = run["budget"], run["curves"]["env_steps"]
    cell = f"{env_steps[-1] if env_steps else NONE} / {budget['steps']}"
    if not run["finished"]:
        cell += " (stopped early)"
    if budget["steps"] != budget["thesis_steps"]:
        cell += f" (thesis {budget['thesis_steps']})"
    return cell


def row(label: str, run: dict, metrics: tuple) -> list[str]:
    """The cells of one run."""
    c = run["curves"]
    late = [sig3(c[m]["max_last_fifth"]) if m in c else NONE for m in cost_metrics(metrics)]
    return [
        label,
        run["algo"],
        run["env"],
        str(len(run["seeds"])),
        steps_cell(run),
        *[mean_sd(c.get(m)) for m in metrics],
        *late,
        sig3(train_seconds(run)),
    ]


def train_seconds(run: dict) -> float | None:
    """Compile + run seconds over every training invocation (``timing.json``), else the
    wall time of this invocation's training, else ``None``."""
    t = run.get("training_s")
    return t["compile_s"] + t["run_s"] if t else run.get("wall_s")


def columns(metrics: tuple) -> list[str]:
    """Column titles."""
    finals = [f"{m} final (mean ± sd)" for m in metrics]
    late = [f"{m} max seed-mean, last fifth" for m in cost_metrics(metrics)]
    head = ["run", "algo", "env", "seeds", "env steps (reached / budget)"]
    return [*head, *finals, *late, "train s"]


def runs_by_device(data: dict) -> dict[str, list[str]]:
    """Run labels by the device their config names (``unknown`` where none)."""
    out: dict[str, list[str]] = {}
    for label, run in data["runs"].items():
        out.setdefault(str(run.get("versions", {}).get("device", "unknown")), []).append(label)
    return dict(sorted(out.items()))


def notes(data: dict) -> list[str]:
    """Budget reasons and how to read the numbers."""
    out = ["mean ± sd: over seeds (sd with ddof 0) at the last evaluation."]
    by_device = runs_by_device(data)
    where = "the device of the header" if len(by_device) < 2 else "the run's device (below)"
    out.append(
        "train s: compile + run seconds summed over the run's training invocations "
        f"(its timing.json), on {where}."
    )
    if len(by_device) > 1:
        cells = [f"{', '.join(labels)} on {device}" for device, labels in by_device.items()]
        out.append("devices: " + "; ".join(cells))
    if any("sweep_point" in run for run in data["runs"].values()):
        out.append("train s of a grid point: the whole swept program.")
    if any(train_seconds(run) is None for run in data["runs"].values()):
        out.append(f"train s {NONE}: no timing recorded (trained before timing.json existed).")
    counted = {k: r["diverged"] for k, r in data["runs"].items() if r.get("diverged")}
    if counted:
        cells = [f"{k} {sig3(d['train'])} / {sig3(d['eval'])}" for k, d in counted.items()]
        out.append("diverged physics steps (train / eval, all seeds): " + "; ".join(cells))
    taken = {k: r["from"] for k, r in data["runs"].items() if r.get("from")}
    if taken:
        out.append(
            "from another module's report: " + "; ".join(f"{k} {v}" for k, v in taken.items())
        )
    kept = [k for k, r in data["runs"].items() if r.get("kept") and not r.get("from")]
    if kept:
        out.append(f"kept from the earlier report (no run folder this time): {', '.join(kept)}")
    for label, run in data["runs"].items():
        if run["budget"]["reason"] is not None:
            out.append(f"budget of {label}: {run['budget']['reason']}")
    return out


def markdown(data: dict, metrics: tuple, now: datetime.datetime | None = None) -> str:
    """The whole ``.md`` text."""
    cols = columns(metrics)
    lines = [f"# {data['experiment']}", "", header(data, now), "", data["claim"], ""]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(row(k, r, metrics)) + " |" for k, r in data["runs"].items()]
    return "\n".join(lines + [""] + [f"- {n}" for n in notes(data)]) + "\n"


def write(path: Path, data: dict, metrics: tuple) -> None:
    """Write :func:`markdown` to ``path``."""
    Path(path).write_text(markdown(data, metrics))
