"""Divergences per 1e7 uniform-random-action env steps for every MJX task.

For each name it compiles one program -- ``--unroll`` steps of ``--num-envs`` vmapped envs
through the trainers' own ``lyajax.rollout.env_step`` (auto-reset from states drawn once per
call, as the training loops do on costly envs) -- and calls it until ``--steps`` env steps
are done or ``--max-seconds`` have passed. It counts, over every env step:

* ``diverged``: steps the env's physics guard discarded (``info["diverged"]``: a velocity
  beyond the model's bound in some substep, or a non-finite state; ``envs_jax.mjx.base``);
* ``nan_state``: the subset that was non-finite;
* ``implausible``: accepted steps whose reward, cost or safety cost handed to the learner
  is above 1e3 in magnitude (or non-finite, which the guard excludes). The guard bounds
  them only through the velocity bound (HalfCheetah / Ant: |v| <= 800 m/s, so b <= 6.4e5);
  b > 1e3 means |v| > 34 m/s, ten times the XML solver's peak root speed under random
  actions (3.3 m/s, CPU MuJoCo): physics that is wrong without having exploded;
* ``near_bound``: accepted steps whose ``max |qvel| / bound`` exceeds 0.5, and the peak of that
  ratio (how close the accepted physics comes to the guard);
* the largest ``|reward|``, ``|cost|`` and ``|safety cost|`` handed to the learner;

and reports rates per 1e7 env steps with an exact Poisson 95 % upper bound (the rate that 0
events in n steps still allow is 3.0e7 / n). Episodes end at the env's time limit.

The JSON (``--out``) holds the device, versions, the config and one row per name, and is
rewritten after each name (and every ``--save-every`` seconds within one), so a killed job
keeps its finished rows. ``--fast-iterations`` / ``--fast-ls-iterations`` change the
``*-fast`` solver variant (``envs_jax.mjx.base.SOLVERS["fast"]``) for trying settings.

One compiled call is ``--num-envs x --unroll`` env steps (4096 x 50 = 204 800 by default);
the ``--max-seconds`` cap is checked between calls, so a call of a slow solver (``ant-safe``:
~14 k env steps/s at 4096 envs on one H100, December 2026) may overrun it by one call.
GPU, about 4 minutes on one H100 (compiles ~12-50 s per name): ``python -m benchmarks run
mjx-stability`` (``benchmarks/suites.py``: these four names, ``--max-seconds 25``, and the
file stamped for ``benchmarks/results``), or directly::

    python -m benchmarks.mjx_stability --names halfcheetah-safe-fast ant-safe-fast \
        halfcheetah-safe ant-safe --max-seconds 25 --out mjx_stability.json

CPU smoke run: ``--tiny`` (4 envs, 40 steps, one name unless ``--names``). Any registered
env name is accepted (classic envs have no bound: their ``peak_qvel_ratio`` is null).
Needs only jax, mujoco, mujoco-mjx, gymnasium (its model files) and this repository.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import jax
import jax.numpy as jnp

from benchmarks import common

IMPLAUSIBLE = 1e3  # |reward|, |cost|, |safety cost| above this count as implausible
NEAR = 0.5  # accepted steps with max |qvel| / bound above this count as near the bound
COUNTS = ("steps", "episodes", "diverged", "nan_state", "implausible", "near_bound")
#: Maxima over the steps handed to the learner (finite by the guard; how large they get).
PEAKS = ("peak_qvel_ratio", "max_abs_reward", "max_abs_cost", "max_abs_safety_cost")


def poisson_upper(k: int, n: float, per: float = 1e7, level: float = 0.95) -> float:
    """Upper ``level`` bound of a Poisson rate, ``k`` events in ``n`` steps, per ``per`` steps."""
    if n <= 0:
        return math.inf
    alpha = 1.0 - level
    if k > 200:  # normal approximation of the exact bound, ample at this count
        lam = k + 1.645 * math.sqrt(k) + 1.0
    else:
        lo, hi = float(k), float(k) + 10.0 * math.sqrt(k + 1.0) + 10.0
        for _ in range(100):  # bisection on P(X <= k; lam) = alpha
            lam = 0.5 * (lo + hi)
            cdf = sum(math.exp(-lam + i * math.log(lam) - math.lgamma(i + 1)) for i in range(k + 1))
            lo, hi = (lam, hi) if cdf > alpha else (lo, lam)
        lam = hi
    return lam / n * per


def _qvel_bound(env: Any):
    """The env's ``[nv]`` velocity bound, or ``None`` for envs without one."""
    sim = getattr(getattr(env, "unwrapped", env), "sim", None)
    bound = getattr(sim, "qvel_bound", None)
    return None if bound is None else jnp.asarray(bound)


def _qvel(state: Any):
    sim = state.sim
    return getattr(sim, "data", sim).qvel


def make_chunk(env: Any, params: Any, num_envs: int, unroll: int):
    """``chunk(key, states) -> (states, counts)``: ``unroll`` random-action steps of every env."""
    from lyajax.rollout import env_step

    bound = _qvel_bound(env)
    zero_info = jnp.zeros((num_envs,), jnp.float32)

    def one_step(carry, key):
        states, fresh, tot = carry
        k_act, k_env = jax.random.split(key)
        acts = jax.random.uniform(k_act, (num_envs, env.action_size), jnp.float32, -1.0, 1.0)
        keys = jax.random.split(k_env, num_envs)
        step = lambda k, s, a, f: env_step(env, params, k, s, a, f)
        states, tr, nxt = jax.vmap(step)(keys, states, acts, fresh)
        signals = jnp.stack([tr.reward, tr.cost, tr.safety_cost])
        bad = jnp.any(~jnp.isfinite(signals) | (jnp.abs(signals) > IMPLAUSIBLE), axis=0)
        if bound is None:
            ratio = jnp.zeros((num_envs,), jnp.float32)
        else:
            ratio = jnp.max(jnp.abs(_qvel(nxt)) / bound, axis=-1)
        diverged = nxt.info.get("diverged", zero_info)
        new = {
            "steps": jnp.float32(num_envs),
            "episodes": jnp.sum(jnp.maximum(tr.terminated, tr.truncated)),
            "diverged": jnp.sum(diverged),
            "nan_state": jnp.sum(nxt.info.get("nan_state", zero_info)),
            "implausible": jnp.sum(bad),
            "near_bound": jnp.sum((ratio > NEAR) & (diverged == 0)),
            "peak_qvel_ratio": jnp.max(jnp.where(diverged == 0, ratio, 0.0)),
        }
        for name, peak in zip(PEAKS[1:], jnp.max(jnp.abs(signals), axis=1)):
            new[name] = peak
        tot = {k: jnp.maximum(tot[k], v) if k in PEAKS else tot[k] + v for k, v in new.items()}
        return (states, fresh, tot), None

    def chunk(key, states, first):
        """``first``: ``[]`` bool, ``states`` are placeholders (start from reset states)."""
        k_reset, k_run = jax.random.split(key)
        keys = jax.random.split(k_reset, 2 * num_envs)
        starts = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
        start = jax.tree.map(lambda x: x[:num_envs], starts)
        fresh = jax.tree.map(lambda x: x[num_envs:], starts)
        states = jax.tree.map(lambda a, b: jnp.where(first, a, b), start, states)
        tot = {k: jnp.zeros((), jnp.float32) for k in (*COUNTS, *PEAKS)}
        carry, _ = jax.lax.scan(one_step, (states, fresh, tot), jax.random.split(k_run, unroll))
        return carry[0], carry[2]

    return chunk


def placeholder_states(env: Any, params: Any, num_envs: int):
    """All-zero ``[num_envs]`` env states shaped like ``env.reset``'s (nothing runs: an eager
    vmapped MJX reset is minutes of op-by-op dispatch on CPU; the chunk resets in-program)."""
    shapes = jax.eval_shape(lambda k: env.reset(k, params), jax.random.key(0))
    return jax.tree.map(lambda x: jnp.zeros((num_envs, *x.shape), x.dtype), shapes)


def _rates(row: dict) -> dict:
    n = row["steps"]
    out = {}
    for name in ("diverged", "nan_state", "implausible"):
        k = int(row[name])
        out[f"{name}_per_1e7"] = k / n * 1e7 if n else None
        out[f"{name}_per_1e7_upper95"] = poisson_upper(k, n)
    return out


def run_name(name: str, args: argparse.Namespace, save) -> dict:
    """Compile and run one name until its step or time budget is spent; returns its row."""
    import envs_jax

    t0 = time.perf_counter()
    env, params = envs_jax.make(name)
    row: dict[str, Any] = {"name": name, "solver": common.solver_record(env), "complete": False}
    chunk = make_chunk(env, params, args.num_envs, args.unroll)
    key = jax.random.key(args.seed)
    states = placeholder_states(env, params, args.num_envs)
    compiled = jax.jit(chunk).lower(key, states, jnp.asarray(True)).compile()
    row["build_and_compile_s"] = time.perf_counter() - t0
    totals = {k: 0.0 for k in (*COUNTS, *PEAKS)}
    t_run, last_save = time.perf_counter(), time.perf_counter()
    cap = math.inf if args.max_seconds is None else args.max_seconds
    while totals["steps"] < args.steps and time.perf_counter() - t_run < cap:
        key, k = jax.random.split(key)
        states, counts = compiled(k, states, jnp.asarray(totals["steps"] == 0))
        counts = {c: float(v) for c, v in jax.device_get(counts).items()}
        for c, v in counts.items():
            totals[c] = max(totals[c], v) if c in PEAKS else totals[c] + v
        row.update(totals, run_s=time.perf_counter() - t_run)
        if time.perf_counter() - last_save > args.save_every:
            save(row)
            last_save = time.perf_counter()
        progress = f"{name}: {totals['steps']:.0f} steps, {totals['diverged']:.0f} diverged"
        print(f"\r{progress}", end="", file=sys.stderr)
    print(file=sys.stderr)
    row["steps_per_s"] = totals["steps"] / max(row.get("run_s", 0.0), 1e-9)
    row["peak_qvel_ratio"] = totals["peak_qvel_ratio"] if _qvel_bound(env) is not None else None
    row.update(_rates(totals), complete=True)
    return row


def parse(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--names", nargs="+", default=None, help="env names (default: every MJX name)")
    p.add_argument("--steps", type=int, default=10_000_000, help="env steps per name (budget)")
    p.add_argument("--max-seconds", type=float, default=None, help="run time cap per name")
    p.add_argument("--num-envs", type=int, default=4096, help="vmapped envs")
    p.add_argument("--unroll", type=int, default=50, help="steps per env per compiled call")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save-every", type=float, default=10.0, help="seconds between rewrites")
    p.add_argument("--fast-iterations", type=int, default=None, help="'fast' variant iterations")
    p.add_argument("--fast-ls-iterations", type=int, default=None, help="its line-search steps")
    p.add_argument("--tiny", action="store_true", help="CPU smoke run: 4 envs, 40 steps")
    p.add_argument("--out", default=None, help="JSON path (default: ./mjx_stability_<device>)")
    args = p.parse_args(argv)
    if args.tiny:
        args.num_envs, args.unroll, args.steps = 4, 10, 40
        args.names = args.names or ["halfcheetah-safe-fast"]
    for field in ("steps", "num_envs", "unroll"):
        if getattr(args, field) < 1:
            p.error(f"--{field.replace('_', '-')} must be >= 1, got {getattr(args, field)}")
    return args


def main(argv=None) -> dict:
    import envs_jax
    from envs_jax.mjx import NAMES as MJX_NAMES
    from envs_jax.mjx import base

    args = parse(argv)
    names = args.names or list(MJX_NAMES)
    unknown = [n for n in names if n not in envs_jax.names()]
    if unknown:
        raise SystemExit(f"unknown env name(s) {unknown}; known: {', '.join(envs_jax.names())}")
    fast = dict(base.SOLVERS["fast"])
    for opt in ("iterations", "ls_iterations"):
        if getattr(args, f"fast_{opt}") is not None:
            fast[opt] = getattr(args, f"fast_{opt}")
    base.SOLVERS["fast"] = fast
    out = args.out or f"mjx_stability_{common.device_tag()}.json"
    config = {k: v for k, v in vars(args).items() if k != "out"} | {"fast_solver": fast}
    record = {"environment": common.environment_record(), "config": config, "rows": []}
    for name in names:
        done = list(record["rows"])
        save = lambda row, done=done: common.write_json(out, record | {"rows": [*done, row]})
        try:
            row = run_name(name, args, save)
        except Exception as e:  # e.g. a compile out of GPU memory, a missing asset package
            row = {"name": name, "complete": False, "error": f"{type(e).__name__}: {e}"[:2000]}
            print(f"{name}: {row['error']}", file=sys.stderr)
        record["rows"].append(row)
        common.write_json(out, record)
    print(summary(record["rows"]))
    print(f"wrote {out}", file=sys.stderr)
    return record


def summary(rows: list[dict]) -> str:
    """Markdown table of the rows (rates per 1e7 env steps)."""
    header = ["name", "env steps", "diverged", "per 1e7 (95 % upper)", "nan_state",
              "peak ratio", "max |r|", "max |b|"]  # fmt: skip
    table = []
    for r in rows:
        if "error" in r:
            table.append([r["name"], "–", "–", r["error"][:60], *["–"] * 4])
            continue
        rate = f"{r['diverged_per_1e7']:.3g} ({r['diverged_per_1e7_upper95']:.3g})"
        peaks = [r["peak_qvel_ratio"], r["max_abs_reward"], r["max_abs_safety_cost"]]
        table.append([r["name"], r["steps"], r["diverged"], rate, r["nan_state"], *peaks])
    return common.markdown_table(table, header)


if __name__ == "__main__":
    main()
