"""The README's headline paragraph, generated from the same result files as RESULTS.md.

One sentence per suite with GPU results; each names its card and date. Ratios are computed
from two rates of one file (the peer measured in the same job).
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence

from benchmarks.adapters import Result
from benchmarks.common import format_number as num
from benchmarks.tables import sb3_family, sb3_rates


def _span(values: Sequence[float], digits: int = 2) -> str:
    lo, hi = min(values), max(values)
    return (
        f"{lo:.{digits}f}"
        if f"{lo:.{digits}f}" == f"{hi:.{digits}f}"
        else (f"{lo:.{digits}f}–{hi:.{digits}f}")
    )


def _where(results: Sequence[Result]) -> str:
    cards = sorted({r.card for r in results})
    dates = sorted({r.date for r in results})
    when = dates[0] if len(dates) == 1 else f"{dates[0]} to {dates[-1]}"
    return f"{' / '.join(cards)}, {when}"


def _gpu(results: Sequence[Result], suite: str) -> list[Result]:
    return [r for r in results if r.suite == suite and r.gpu]


def envs_sentence(results: Sequence[Result]) -> str | None:
    files = _gpu(results, "envs")
    if not files:
        return None
    res = files[-1]
    top = max(r["batch"] for r in res.rows)
    rates = [r["env_steps_per_s"] for r in res.rows if r["batch"] == top]
    return (
        f"classic envs {num(min(rates))}–{num(max(rates))} env steps/s at {top} parallel "
        f"envs ({_where([res])})"
    )


def offpolicy_sentence(results: Sequence[Result]) -> str | None:
    files = [r for r in _gpu(results, "offpolicy") if any(x["impl"] == "sb3" for x in r.rows)]
    if not files:
        return None
    res = files[-1]
    sb3 = next(x for x in res.rows if x["impl"] == "sb3")["env_steps_per_s"]
    lac = sorted(
        (x for x in res.rows if x["algo"] == "lac" and x["impl"] == "lyajax"),
        key=lambda x: x["seeds"],
    )
    if not lac:
        return None
    most, one = lac[-1], lac[0]
    over = [x for x in lac if x["env_steps_per_s"] / sb3 >= 100]
    compiles = [x["compile_s"] for x in lac]
    text = (
        f"LAC on `{res.record.get('env', 'cartpole-cost')}` {num(most['env_steps_per_s'])} "
        f"seed-steps/s with {most['seeds']} vmapped seeds, "
        f"{most['env_steps_per_s'] / sb3:.0f}x one Stable-Baselines3 SAC process"
    )
    if over:
        text += f" ({over[0]['env_steps_per_s'] / sb3:.0f}x at {over[0]['seeds']} seeds"
        text += f", {one['env_steps_per_s'] / sb3:.0f}x at {one['seeds']})"
    return text + f", compile {_span(compiles, 1)} s ({_where([res])})"


def mjx_sentence(results: Sequence[Result]) -> str | None:
    files = _gpu(results, "mjx")
    same = [(res, r) for res in files for r in res.rows if r.get("brax_samerobot_env_steps_per_s")]
    fresh = [
        (res, r)
        for res in files
        for r in res.rows
        if r.get("raw_baseline") and "control" not in res.file
    ]
    if not same or not fresh:
        return None
    vs = [r["env_steps_per_s"] / r["brax_samerobot_env_steps_per_s"] for _, r in same]
    raw = [r["env_steps_per_s"] / r["raw_env_steps_per_s"] for _, r in fresh]
    tasks = sorted({r["env"] for _, r in same})
    shared = sum(1 for res, _ in same if res.conditions)
    text = (
        f"MJX tasks {_span(vs)}x brax's env code stepping the same model and solver "
        f"({len(same)} rows: {', '.join(tasks)}; {_where([res for res, _ in same])}"
    )
    if shared:
        text += f"; {shared} of them timed beside other benchmark processes"
    return text + f"), and {_span(raw)}x the raw `mjx.step` rate of their own model"


def onpolicy_sentence(results: Sequence[Result]) -> str | None:
    for res in reversed(_gpu(results, "onpolicy")):
        brax = next((r for r in res.rows if r.get("peer") == "brax" and r.get("epoch_s")), None)
        ours = {r["algo"]: r for r in res.rows if r.get("peer") == "lyajax" and r["seeds"] == 1}
        if brax and ours:
            break
    else:
        return None
    parts = [
        f"{a.upper()} {r['env_steps_per_s'] / brax['env_steps_per_s']:.2f}x"
        for a, r in sorted(ours.items(), reverse=True)
    ]
    compiles = [r["compile_s"] for r in ours.values()]
    env = res.record.get("args", {}).get("env", "brax:ant")
    many = [r for r in res.rows if r.get("peer") == "lyajax" and r["seeds"] > 1]
    text = (
        f"on-policy on `{env}` at brax's published PPO config: {' and '.join(parts)} brax PPO "
        f"({num(brax['env_steps_per_s'])} env steps/s), compile {_span(compiles, 0)} s"
    )
    for r in many:
        base = ours.get(r["algo"])
        if base:
            text += (
                f", {r['seeds']} vmapped seeds {r['wall_s'] / base['wall_s']:.1f}x the wall of one"
            )
    return text + f" ({_where([res])})"


def _mjx_train_parts(res: Result) -> list[str]:
    """``ALGO on `env` N seed-steps/s with S seeds (Rx SB3 FAMILY)`` per row of ours that has
    a Stable-Baselines3 row of its family in the same file."""
    sb3 = sb3_rates(res)
    parts = []
    for r in res.rows:
        family = sb3_family(r["algo"])
        peer = sb3.get(family)
        if r["impl"] == "sb3" or not r.get("env_steps_per_s") or not peer:
            continue
        parts.append(
            f"{r['algo'].upper()} on `{r['env']}` {num(r['env_steps_per_s'])} seed-steps/s "
            f"with {r['seeds']} seeds ({r['env_steps_per_s'] / peer:.1f}x SB3 {family.upper()})"
        )
    return parts


def mjx_train_sentence(results: Sequence[Result]) -> str | None:
    per_file = [
        f"{', '.join(parts)} ({_where([res])})"
        for res in _gpu(results, "mjx-train")
        if (parts := _mjx_train_parts(res))
    ]
    if not per_file:
        return None
    return (
        f"`lyajax train` at its MJX defaults, against Stable-Baselines3 on gymnasium's CPU "
        f"`HalfCheetah-v5` in one process of the same machine: {'; '.join(per_file)}"
    )


def headline(results: Sequence[Result]) -> str:
    """The README block: a lead line, then one bullet per suite with GPU results."""
    found = [f(results) for f in (envs_sentence, offpolicy_sentence, mjx_sentence,
                                  onpolicy_sentence, mjx_train_sentence)]  # fmt: skip
    found = [s for s in found if s]
    if not found:
        return "No GPU benchmark results are recorded yet."
    lead = (
        "Headline numbers (generated by `python -m benchmarks report` from the files in "
        "`benchmarks/results/`; peers, settings and caveats in `benchmarks/RESULTS.md`):"
    )
    wrap = dict(width=95, break_long_words=False, break_on_hyphens=False)
    bullets = [textwrap.fill(f"{s[0].upper()}{s[1:]}.", initial_indent="- ",
                             subsequent_indent="  ", **wrap) for s in found]  # fmt: skip
    return "\n".join([textwrap.fill(lead, **wrap), "", *bullets])
