"""``lyajax eval RUN_DIR``: evaluate a trained run, optionally under perturbations.

Loads every seed's final policy (or the latest checkpoint's), builds the protocol's
conditions (forces, periods, parameter values), and runs conditions x seeds x episodes
in ONE compiled program. Results go to ``RUN_DIR/eval/<name>.json`` (summary with
confidence intervals, config, device, timings), ``<name>.csv`` (per condition and seed)
and ``<name>_episodes.npz`` (every episode's record); training files are never written.

Death is the env's own termination before its time limit (CartPole: |theta| beyond
``theta_threshold`` -- 40 deg by default, the thesis text -- or |x| beyond ``x_threshold``);
each episode's peak |observation| is recorded too, so a tighter threshold (the
thesis-era code's 20 deg) can be applied to the same episodes afterwards.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

from lyajax import cli_options, runs
from lyajax.evaluation import protocols as P
from lyajax.evaluation import summary
from lyajax.evaluation.episodes import evaluate_grid
from lyajax.evaluation.loading import LoadedRun, load_run
from lyajax.rollout import eval_horizon


def disturbances(args: argparse.Namespace) -> list[tuple[str, dict, P.Disturbance]]:
    """The ``(label, values, Disturbance)`` list of the impulse/sinusoid options."""
    out = []
    if args.impulse is not None:
        every = args.constant_impulse or 0
        for f in P.parse_floats(args.impulse, "--impulse"):
            d = P.make_disturbance(impulse=f, impulse_at=args.impulse_at, impulse_every=every)
            label = f"impulse F={f:g} every {every}" if every else f"impulse F={f:g}"
            out.append((label, {"impulse": f}, d))
    if args.sinusoid is not None:
        if args.period is None:
            raise ValueError("--sinusoid needs --period P1,P2,... (env steps)")
        for a in P.parse_floats(args.sinusoid, "--sinusoid"):
            for per in P.parse_floats(args.period, "--period"):
                if per <= 0:
                    raise ValueError(f"--period {per:g}: must be > 0 env steps")
                d = P.make_disturbance(sin_amplitude=a, sin_period=per)
                out.append((f"sinusoid A={a:g} P={per:g}", {"amplitude": a, "period": per}, d))
    return out or [("none", {}, P.make_disturbance())]


def check_env_supports(loaded: LoadedRun, dists: Sequence, impulse_at: int) -> None:
    """Refuse perturbations the env cannot take, before compiling."""
    perturbed = any(label != "none" for label, _, _ in dists)
    fields = loaded.env_params._fields
    if "disturbance" not in fields:
        raise ValueError(f"{loaded.env_name}: its params have no 'disturbance' field")
    if perturbed and not hasattr(loaded.env, "disturbance_direction"):
        raise ValueError(f"{loaded.env_name}: no disturbance_direction; cannot be perturbed")
    horizon = eval_horizon(loaded.env)
    if any(d.impulse > 0 and d.impulse_every == 0 for _, _, d in dists) and impulse_at >= horizon:
        raise ValueError(f"--impulse-at {impulse_at}: beyond the episode length {horizon}")


def run_grid(
    loaded: LoadedRun,
    conditions: Sequence,
    episodes: int,
    *,
    deterministic=True,
    eval_seed: int = 0,
) -> tuple[Any, dict]:
    """Compile and run the grid; ``(EpisodeRecord [C, S, E], timings)``."""
    if episodes < 1:
        raise ValueError(f"--episodes {episodes}: must be >= 1")
    dist, params = P.stack_conditions(conditions, loaded.env_params)
    base = jax.random.key(eval_seed)
    keys = jax.vmap(lambda s: jax.random.split(jax.random.fold_in(base, s), episodes))(
        np.asarray(loaded.seeds, np.uint32)
    )
    horizon = eval_horizon(loaded.env)

    def program(dist, params, states, keys):
        return evaluate_grid(
            loaded.env, loaded.agent.act, dist, params, states, keys, horizon, deterministic
        )

    t0 = time.perf_counter()
    compiled = jax.jit(program).lower(dist, params, loaded.states, keys).compile()
    t1 = time.perf_counter()
    rec = jax.block_until_ready(compiled(dist, params, loaded.states, keys))
    t2 = time.perf_counter()
    n = len(conditions) * len(loaded.seeds) * episodes
    return rec, {"compile_s": t1 - t0, "run_s": t2 - t1, "episodes": n, "horizon": horizon}


def build_conditions(args: argparse.Namespace, loaded: LoadedRun) -> list:
    """Conditions of the command's options (validated against the env)."""
    dists = disturbances(args)
    check_env_supports(loaded, dists, args.impulse_at)
    sweeps = [P.parse_sweep(s, loaded.env_params) for s in args.sweep_param]
    return P.grid(dists, sweeps)


def default_name(args: argparse.Namespace) -> str:
    """Output stem: the protocols used, e.g. ``impulse``, ``sinusoid``, ``sweep-length``."""
    parts = [k for k in ("impulse", "sinusoid") if getattr(args, k) is not None]
    parts += [f"sweep-{s.split('=')[0].strip()}" for s in args.sweep_param]
    if args.env:
        parts.insert(0, args.env)
    return "_".join(parts) or "plain"


def write_results(out_dir: Path, name: str, record: dict, rec: Any, rows: list) -> list[Path]:
    """The three result files (atomic each); returns their paths."""
    out_dir.mkdir(exist_ok=True)
    paths = [out_dir / f"{name}.json", out_dir / f"{name}.csv", out_dir / f"{name}_episodes.npz"]
    runs.write_json(paths[0], record)
    summary.write_csv(paths[1], rows)
    summary.write_episodes(paths[2], rec)
    return paths


def cmd_eval(args: argparse.Namespace) -> int:
    """``lyajax eval``: load, build the conditions, run one program, write and print."""
    run_dir = Path(args.run_dir)
    seeds = runs.parse_seeds(args.seeds) if args.seeds else None
    name = args.name or default_name(args)
    out_dir = cli_options.output_dir(args, "eval", name)
    if args.render:
        from lyajax.evaluation.render import check_path

        check_path(args.render)
        os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen MuJoCo rendering, no display
    loaded = load_run(
        run_dir, checkpoint=args.checkpoint, seeds=seeds, env_name=args.env, env_sets=args.set
    )
    conditions = build_conditions(args, loaded)
    rec, timing = run_grid(
        loaded,
        conditions,
        args.episodes,
        deterministic=not args.stochastic,
        eval_seed=args.eval_seed,
    )
    rows = summary.summarise(rec, conditions, loaded.seeds)
    record = {
        "run_dir": str(run_dir),
        "algo": loaded.record["algo"],
        "train_env": loaded.record["env"],
        "env": loaded.env_name,
        "env_sets": list(args.set),
        "policy": loaded.source,
        "deterministic": not args.stochastic,
        "episodes_per_seed": args.episodes,
        "impulse_at": args.impulse_at,
        "constant_impulse_every": args.constant_impulse or 0,
        "eval_seed": args.eval_seed,
        "death": "the env terminated the episode before its time limit",
        "timing": timing,
        "versions": runs.versions(),
        "conditions": rows,
    }
    paths = write_results(out_dir, name, record, rec, rows)
    print(summary.table(rows, recovery=args.recovery))
    if args.render:
        from lyajax.evaluation import render

        key = jax.random.fold_in(jax.random.key(args.eval_seed), loaded.seeds[0])
        key = jax.random.split(key, args.episodes)[0]
        path = render.render_episode(args.render, loaded, conditions[0], key, not args.stochastic)
        print(f"rendered {path}")
    print(
        f"{timing['episodes']} episodes: compile {timing['compile_s']:.1f} s, "
        f"run {timing['run_s']:.2f} s -> {paths[0]}"
    )
    return 0


def add_parser(sub: Any) -> None:
    """Register ``lyajax eval`` on the sub-command parsers of ``lyajax``."""
    what = "evaluate a trained run, optionally under perturbations"
    e = cli_options.run_reader(sub, "eval", what, __doc__, verb="evaluate", episodes=50)
    e.add_argument("--env", help="evaluate on another env with the same obs/action sizes")
    cli_options.add_repeated(
        e, "--set", "FIELD=VALUE", "env parameter override, repeatable (e.g. --set length=1.0)"
    )
    e.add_argument(
        "--impulse",
        metavar="F1,F2,...",
        help="one impulse of each magnitude (thesis Table 5-4: 80,85,90,95,100)",
    )
    e.add_argument(
        "--impulse-at",
        type=int,
        default=100,
        help="step of the impulse (thesis: 100; LAC paper code: 200)",
    )
    e.add_argument(
        "--constant-impulse",
        type=int,
        nargs="?",
        const=20,
        metavar="EVERY",
        help="repeat the impulse at every t %% EVERY == 0 (LAC paper code: 20)",
    )
    e.add_argument(
        "--sinusoid",
        metavar="A1,A2,...",
        help="A sin(2 pi t / P + phase), phase ~ U(0, pi) per episode",
    )
    e.add_argument("--period", metavar="P1,P2,...", help="sinusoid periods in env steps")
    cli_options.add_repeated(
        e,
        "--sweep-param",
        "FIELD=v1,v2,...",
        "evaluate at each value of an env parameter; repeatable (product)",
    )
    e.add_argument(
        "--recovery",
        action="store_true",
        help="print the recovery columns: steps until the safety cost is <= 1e-4, the share "
        "of episodes that enter the safe set and stay, and of those safe at the last step",
    )
    e.add_argument(
        "--render",
        metavar="FILE",
        help="draw seed 1's first episode under the first condition into FILE (.gif or .mp4)",
    )
    cli_options.add_output(e, "eval", None, "default: from the options")
    e.set_defaults(fn=cmd_eval)
