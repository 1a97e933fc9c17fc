"""Throughput plots of the report: one SVG per suite, one panel per card (or file).

Drawn with matplotlib's Agg backend into ``benchmarks/plots/<suite>.svg`` with a fixed hash
salt, text kept as text and no date, so the same results give the same bytes (the
report's "no diff after regenerating" holds for the plots too).
"""

from __future__ import annotations

import io
from collections import defaultdict
from collections.abc import Callable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from benchmarks.adapters import Result  # noqa: E402

Series = dict[str, list[tuple[float, float]]]  # line label -> [(x, y)]
Panel = tuple[str, Series]  # title, lines


def _envs(results: Sequence[Result]) -> list[Panel]:
    panels = []
    for res in results:
        lines: Series = defaultdict(list)
        for r in res.rows:
            lines[r["env"]].append((r["batch"], r["env_steps_per_s"]))
        panels.append((f"{res.card}, {res.date}", dict(lines)))
    return panels


def _mjx(results: Sequence[Result]) -> list[Panel]:
    by_card: dict[str, Series] = defaultdict(lambda: defaultdict(list))
    dates: dict[str, set[str]] = defaultdict(set)
    for res in results:
        if not res.gpu or res.conditions and "control" in res.conditions:
            continue
        for r in res.rows:
            if r.get("raw_baseline"):  # current raw baseline only
                by_card[res.card][r["env"]].append((r["batch"], r["env_steps_per_s"]))
                dates[res.card].add(res.date)
    return [
        (f"{card}, {', '.join(sorted(dates[card]))}", dict(lines))
        for card, lines in sorted(by_card.items())
    ]


def _per_file(
    results: Sequence[Result], point: Callable, keep: Callable[[Series], bool] | None = None
) -> list[Panel]:
    """One panel per result file; ``point(row)``: ``(line, x, y)``, or None for no point;
    ``keep(lines)``: whether the file's panel is drawn (default: always)."""
    panels = []
    for res in results:
        lines: Series = defaultdict(list)
        for p in filter(None, map(point, res.rows)):
            lines[p[0]].append(p[1:])
        if keep is None or keep(lines):
            panels.append((f"{res.card}, {res.date}", dict(lines)))
    return panels


def _offpolicy(results: Sequence[Result]) -> list[Panel]:
    point = lambda r: (f"{r['impl']} {r['algo']}", r["seeds"], r["env_steps_per_s"])
    return _per_file(results, point)


def _onpolicy(results: Sequence[Result]) -> list[Panel]:
    def point(r):
        if r.get("env_steps_per_s"):
            return f"{r.get('peer')} {r['algo']}", r["seeds"], r["env_steps_per_s"]
        return None

    return _per_file(results, point, keep=lambda lines: any(k.startswith("lyajax") for k in lines))


def _scaling(results: Sequence[Result]) -> list[Panel]:
    point = lambda r: (r["case"], r["devices"], r["env_steps_per_s"])
    return _per_file(results, point)


#: suite -> (panels, x label, y label)
PLOTS: dict[str, tuple[Callable[[Sequence[Result]], list[Panel]], str, str]] = {
    "envs": (_envs, "parallel envs", "env steps/s"),
    "mjx": (_mjx, "parallel envs", "env steps/s (ours)"),
    "offpolicy": (_offpolicy, "vmapped seeds", "seed-steps/s"),
    "onpolicy": (_onpolicy, "vmapped seeds", "env steps/s"),
    "scaling": (_scaling, "devices", "env steps/s"),
}


def panels(suite: str, results: Sequence[Result]) -> list[Panel]:
    """The non-empty panels of ``suite``'s plot (none: the suite gets no plot)."""
    if suite not in PLOTS:
        return []
    return [p for p in PLOTS[suite][0]([r for r in results if r.suite == suite]) if p[1]]


def svg(suite: str, results: Sequence[Result]) -> str | None:
    """The SVG text of ``suite``'s plot, or ``None`` when there is nothing to draw."""
    _, xlabel, ylabel = PLOTS[suite]
    panels_ = panels(suite, results)
    if not panels_:
        return None
    with plt.rc_context({"svg.hashsalt": "lyajax-benchmarks", "svg.fonttype": "none"}):
        n = len(panels_)
        fig, axes = plt.subplots(1, n, figsize=(5 * n, 3.6), squeeze=False)
        for ax, (title, lines) in zip(axes[0], panels_, strict=True):
            for label, points in sorted(lines.items()):
                xs, ys = zip(*sorted(points), strict=True)
                ax.plot(xs, ys, marker="o", label=label)
            ax.set(xscale="log", yscale="log", title=title, xlabel=xlabel, ylabel=ylabel)
            ax.grid(True, which="major", alpha=0.3)
            ax.legend(fontsize="x-small")
        fig.tight_layout()
        buf = io.StringIO()
        fig.savefig(buf, format="svg", metadata={"Date": None})
        plt.close(fig)
    return buf.getvalue()
