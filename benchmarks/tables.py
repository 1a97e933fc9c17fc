"""Markdown tables of each suite, computed from :class:`benchmarks.adapters.Result` rows.

Ratios are computed here from the two rates of the same file (our row and the peer's row or
column, measured in the same job); a ratio a script stored is not reused. Every table names
the card and date of each row and the file it came from; :func:`files_list` gives each
file's versions and recorded conditions.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from benchmarks.adapters import Result
from benchmarks.common import markdown_table
from envs_jax import xla_cpu

NONE = "No result file yet."


def ratio(a: Any, b: Any) -> str:
    """``a / b`` to 2 decimals, ``–`` where either is missing or zero."""
    if not a or not b:
        return "–"
    x = a / b
    return f"{x:.0f}" if x >= 100 else f"{x:.1f}" if x >= 10 else f"{x:.2f}"


def fixed(x: Any, digits: int = 1) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def per_file_table(
    results: Sequence[Result], columns: Sequence[str], rows_of: Callable[[Result], list]
) -> str:
    """``card | date | columns | file``: the rows ``rows_of(res)`` (their own cells) of every
    result file, each behind the file's card and date and before its name."""
    head = ["card", "date", *columns, "file"]
    rows = [
        [res.card, res.date, *cells, f"`{res.file}`"] for res in results for cells in rows_of(res)
    ]
    return markdown_table(rows, head) if rows else NONE


def each_row(cells: Callable[[dict], list]) -> Callable[[Result], list]:
    """``rows_of`` of a table whose cells are those of one row alone."""
    return lambda res: [cells(r) for r in res.rows]


def files_list(results: Sequence[Result]) -> str:
    """One bullet per file: name, card, date, versions and recorded conditions."""
    lines = []
    for r in results:
        extra = f"; {r.conditions}" if r.conditions else ""
        lines.append(f"- `{r.file}`: {r.card}, {r.date}, {r.versions}{extra}")
    return "\n".join(lines)


def envs_table(res: Result) -> str:
    batches = sorted({r["batch"] for r in res.rows})
    names = sorted({r["env"] for r in res.rows})
    cell = {(r["env"], r["batch"]): r for r in res.rows}
    head = ["env", *(f"{b} envs (steps/s)" for b in batches), f"compile s ({batches[-1]})"]
    rows = []
    for name in names:
        rates = [cell.get((name, b), {}).get("env_steps_per_s") for b in batches]
        rows.append([name, *rates, fixed(cell.get((name, batches[-1]), {}).get("compile_s"), 2)])
    return markdown_table(rows, head)


def envs_tables(results: Sequence[Result]) -> str:
    if not results:
        return NONE
    parts = []
    for res in results:
        if not res.rows:  # killed before its first row
            parts.append(f"**{res.card}, {res.date}** (`{res.file}`): no row finished.")
            continue
        cfg = res.record.get("config", {})
        parts.append(
            f"**{res.card}, {res.date}** (`{res.file}`; scan of {cfg.get('steps')} steps, "
            f"median of {cfg.get('repeats')} calls)\n\n{envs_table(res)}"
        )
    return "\n\n".join(parts)


_MJX_COLUMNS = ("task", "Newton iterations", "batch", "ours (env steps/s)",
                "raw mjx.step ÷ frame_skip", "ours / raw", "brax code, our model",
                "ours / brax code", "brax robot, our solver", "ours / brax robot",
                "brax robot, own solver", "compile s (ours)", "raw baseline")  # fmt: skip


def newton_iterations(r: dict) -> Any:
    """The solver iterations a row's model ran with, ``–`` where the row did not record them."""
    return (r.get("solver") or {}).get("iterations", "–")


def _mjx_cells(r: dict) -> list:
    ours = r.get("env_steps_per_s")
    same = r.get("brax_samerobot_env_steps_per_s")
    matched = r.get("brax_matched_env_steps_per_s")
    own = r.get("brax_own_env_steps_per_s") or r.get("brax_env_steps_per_s")
    baseline = r.get("raw_baseline", "rest pose, zero control (superseded)")
    raw = r.get("raw_env_steps_per_s")
    return [r["env"], newton_iterations(r), r["batch"], ours, raw, ratio(ours, raw), same,
            ratio(ours, same), matched, ratio(ours, matched), own, fixed(r.get("compile_s")),
            baseline]  # fmt: skip


def mjx_table(results: Sequence[Result]) -> str:
    return per_file_table(results, _MJX_COLUMNS, each_row(_mjx_cells))


_OFFPOLICY_COLUMNS = ("impl", "algo", "seeds", "compile s", "seed-steps/s", "grad steps/s",
                      "wall s", "x SB3", "wall / one seed")  # fmt: skip


def _offpolicy_rows(res: Result) -> list:
    sb3 = next((r for r in res.rows if r.get("impl") == "sb3"), {})
    one = {r["algo"]: r["wall_s"] for r in res.rows if r.get("seeds") == 1 and r["impl"] != "sb3"}
    rows = []
    for r in res.rows:
        ours = r.get("impl") != "sb3"
        rows.append([r["impl"], r["algo"], r["seeds"], fixed(r.get("compile_s")),
                     r.get("env_steps_per_s"), r.get("grad_steps_per_s"), fixed(r.get("wall_s"), 2),
                     ratio(r.get("env_steps_per_s"), sb3.get("env_steps_per_s")),
                     ratio(r.get("wall_s"), one.get(r["algo"])) if ours else "–"])  # fmt: skip
    return rows


def offpolicy_table(results: Sequence[Result]) -> str:
    return per_file_table(results, _OFFPOLICY_COLUMNS, _offpolicy_rows)


_XLA_COLUMNS = ("algo", "seeds", "XLA_FLAGS", "compile s", "seed-steps/s", "grad steps/s",
                "wall s", "x default flags")  # fmt: skip


def set_flags(row: dict) -> str:
    """The ``XLA_FLAGS`` a row's process was given, without the XLA:CPU scheduler flag that
    importing ``envs_jax`` adds to every process (:mod:`envs_jax.xla_cpu`)."""
    words = (row.get("xla_flags") or "").split()
    return " ".join(w for w in words if not w.startswith(xla_cpu.OPTION))


def _offpolicy_xla_rows(res: Result) -> list:
    base: dict = {}  # the first default row of each program: the peer
    for r in res.rows:
        if not set_flags(r):
            base.setdefault((r["algo"], r["seeds"]), r)
    rows = []
    for r in res.rows:
        peer = base.get((r["algo"], r["seeds"]), {})
        flags = f"`{set_flags(r)}`" if set_flags(r) else "(default)"
        rows.append([r["algo"], r["seeds"], flags,
                     fixed(r.get("compile_s")), r.get("env_steps_per_s"), r.get("grad_steps_per_s"),
                     fixed(r.get("wall_s"), 2),
                     ratio(r.get("grad_steps_per_s"), peer.get("grad_steps_per_s"))])  # fmt: skip
    return rows


def offpolicy_xla_table(results: Sequence[Result]) -> str:
    return per_file_table(results, _XLA_COLUMNS, _offpolicy_xla_rows)


_ONPOLICY_COLUMNS = ("trainer", "seeds", "compile s", "wall s (brax: fastest epoch)",
                     "env steps/s", "vs brax", "wall / one seed")  # fmt: skip


def _onpolicy_cells(r: dict, brax: dict, one: dict) -> list:
    is_brax = r.get("peer") == "brax"
    compile_s = r.get("train_step_compile_estimate_s") if is_brax else r.get("compile_s")
    wall = min(r["epoch_s"]) if r.get("epoch_s") else r.get("wall_s")
    vs = ratio(r.get("env_steps_per_s"), brax.get("env_steps_per_s")) if r["seeds"] == 1 else "–"
    vs = "peer" if is_brax else vs
    per_seed = ratio(r.get("wall_s"), one.get(r["algo"])) if not is_brax else "–"
    trainer = f"{'brax' if is_brax else 'lyajax'} {r['algo'].upper()}"
    return [trainer, r["seeds"], fixed(compile_s), fixed(wall, 2), r.get("env_steps_per_s"), vs,
            per_seed]  # fmt: skip


def _onpolicy_rows(res: Result) -> list:
    done = [r for r in res.rows if not r.get("skipped")]
    brax = next((r for r in done if r.get("peer") == "brax"), {})
    one = {r["algo"]: r["wall_s"] for r in done if r.get("peer") == "lyajax" and r["seeds"] == 1}
    return [_onpolicy_cells(r, brax, one) for r in done]


def onpolicy_table(results: Sequence[Result]) -> str:
    return per_file_table(results, _ONPOLICY_COLUMNS, _onpolicy_rows)


def _compile_cells(r: dict) -> list:
    what = r.get("mode") or f"compile cache, {r.get('cache')} (lyajax train)"
    return [r.get("env", "cartpole-cost"), what, r.get("num_envs", "–"), fixed(r.get("lower_s")),
            fixed(r.get("compile_s"))]  # fmt: skip


def compile_table(results: Sequence[Result]) -> str:
    columns = ("env", "program", "num_envs", "lower s", "XLA compile s")
    return per_file_table(results, columns, each_row(_compile_cells))


_SCALING_COLUMNS = ("case", "devices", "seeds", "envs", "compile s", "wall s", "seeds/s",
                    "env steps/s", "efficiency")  # fmt: skip


def _scaling_cells(r: dict) -> list:
    return [r["case"], r["devices"], r.get("seeds", 1), r.get("num_envs", "–"),
            fixed(r.get("compile_s")), fixed(r.get("wall_s_median"), 2), r.get("seeds_per_s"),
            r.get("env_steps_per_s"), fixed(r.get("efficiency"), 2)]  # fmt: skip


def scaling_table(results: Sequence[Result]) -> str:
    return per_file_table(results, _SCALING_COLUMNS, each_row(_scaling_cells))


_STABILITY_COLUMNS = ("task", "Newton iterations", "env steps", "diverged", "per 1e7",
                      "95 % upper per 1e7", "non-finite", "implausible",
                      "peak max-abs qvel / bound", "env steps/s")  # fmt: skip
_STABILITY_COUNTS = ("steps", "diverged", "diverged_per_1e7", "diverged_per_1e7_upper95",
                     "nan_state", "implausible")  # fmt: skip


def _stability_cells(r: dict) -> list:
    counts = [r.get(k) for k in _STABILITY_COUNTS]
    return [r["name"], newton_iterations(r), *counts, fixed(r.get("peak_qvel_ratio"), 2),
            r.get("steps_per_s")]  # fmt: skip


def stability_table(results: Sequence[Result]) -> str:
    return per_file_table(results, _STABILITY_COLUMNS, each_row(_stability_cells))


#: The Stable-Baselines3 algorithm each of ours is compared with.
_FAMILY = {"sac": "sac", "lsac": "sac", "ppo": "ppo", "lppo": "ppo"}


def sb3_family(algo: str) -> str:
    """The Stable-Baselines3 algorithm that ``algo`` is divided by."""
    return _FAMILY.get(algo, algo)


def sb3_rates(res: Result) -> dict[str, Any]:
    """Env steps/s of the file's Stable-Baselines3 rows, by algorithm."""
    return {r["algo"]: r.get("env_steps_per_s") for r in res.rows if r["impl"] == "sb3"}


_MJX_TRAIN_COLUMNS = ("impl", "algo", "env", "seeds", "steps / seed", "compile s", "run s",
                      "process wall s", "seed-steps/s", "x SB3")  # fmt: skip


def _mjx_train_rows(res: Result) -> list:
    sb3 = sb3_rates(res)
    rows = []
    for r in res.rows:
        peer = sb3.get(sb3_family(r["algo"])) if r["impl"] != "sb3" else None
        note = r.get("skipped") or ("failed" if r.get("failed") else None)
        rate = r.get("env_steps_per_s") or note
        rows.append([r["impl"], r["algo"], r["env"], r["seeds"], r["steps"],
                     fixed(r.get("compile_s")), fixed(r.get("run_s") or r.get("wall_s")),
                     fixed(r.get("process_wall_s")), rate,
                     ratio(r.get("env_steps_per_s"), peer)])  # fmt: skip
    return rows


def mjx_train_table(results: Sequence[Result]) -> str:
    return per_file_table(results, _MJX_TRAIN_COLUMNS, _mjx_train_rows)


_PONG_ENV_COLUMNS = ("implementation", "device", "envs", "env steps/s", "frames/s",
                     "compile s", "x ale-py")  # fmt: skip


def _pong_env_rows(res: Result) -> list:
    ale = [r["env_steps_per_s"] for r in res.rows if r["impl"].startswith("ale_py")]
    best = max(ale, default=None)
    return [[r["impl"], r["device"], r["batch"], r["env_steps_per_s"], r.get("frames_per_s"),
             fixed(r.get("compile_s")),
             "peer" if r["impl"].startswith("ale_py") else ratio(r["env_steps_per_s"], best)]
            for r in res.rows]  # fmt: skip


def pong_env_table(results: Sequence[Result]) -> str:
    return per_file_table(results, _PONG_ENV_COLUMNS, _pong_env_rows)


_PONG_TRAIN_COLUMNS = ("algo", "env", "seeds", "envs", "unroll", "env steps / call",
                       "compile s", "call s (median)", "env steps/s")  # fmt: skip


def _pong_train_cells(r: dict) -> list:
    return [r["algo"], r["env"], r["seeds"], r["envs"], r["unroll"], r["env_steps_per_call"],
            fixed(r.get("compile_s")), fixed(r.get("call_s_median"), 2),
            r["env_steps_per_s"]]  # fmt: skip


def pong_train_table(results: Sequence[Result]) -> str:
    return per_file_table(results, _PONG_TRAIN_COLUMNS, each_row(_pong_train_cells))
