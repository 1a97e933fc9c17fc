"""How much a deterministic evaluation of a trained run depends on float rounding.

``python -m experiments.eval_rounding RUN_DIR [--steps T] [--out FILE]``

Every seed's deterministic policy is rolled out from the same start (reset key 0) twice:
in a program of its own (one seed's weights) and in one program vmapped over all the run's
seeds (the weights batched, as ``lyajax eval`` and the training loop's evaluation run
them). The two programs compute the same mathematics with differently shaped kernels, so
their float32 results may differ in the last bits. Per seed the JSON gives the first step
at which the observations differ (``None``: bit-identical for ``T`` steps), the largest
absolute observation difference at that step and 10, 50 and 100 steps later, and the
episode length in each program. A closed loop that amplifies those differences (the
Quadrotor's: 2e-7 at step 2 became O(1) within 50 steps on the 2-core development CPU,
2026-12-25) has episode lengths that change from one program to another: its per-seed
deterministic evaluation is one draw, not a fixed number, and only statistics over seeds
mean something. ``--steps`` caps the rollout (default: the env's time limit).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax
import numpy as np

from lyajax import runs
from lyajax.evaluation import loading

LATER = (10, 50, 100)


def divergence(a: np.ndarray, b: np.ndarray) -> dict:
    """Where two observation trajectories ``[T, obs]`` part: the first step whose largest
    absolute difference is nonzero (``None`` if none), that difference, and the largest
    difference ``k`` steps after it for ``k`` in :data:`LATER` (``None`` past the end)."""
    diff = np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64)).max(axis=1)
    hits = np.flatnonzero(diff > 0)
    if hits.size == 0:
        return {"first_step": None, "first_diff": 0.0} | {f"diff_after_{k}": 0.0 for k in LATER}
    first = int(hits[0])
    out = {"first_step": first, "first_diff": float(diff[first])}
    for k in LATER:
        out[f"diff_after_{k}"] = float(diff[first + k]) if first + k < len(diff) else None
    return out


def episode_length(done: np.ndarray) -> int:
    """1 + the index of the first terminated/truncated step (the whole rollout if none)."""
    hits = np.flatnonzero(np.asarray(done))
    return int(hits[0]) + 1 if hits.size else len(done)


def compare(run_dir: Path, steps: int | None = None) -> dict:
    """The per-seed comparison of the module docstring for the run at ``run_dir``."""
    run = loading.load_run(run_dir)
    env, params, agent = run.env, run.env_params, run.agent
    horizon = int(steps or env.max_steps)

    def rollout(state, key):
        start = env.reset(key, params)

        def body(s, k):
            action, _ = agent.act(k, state, s.obs, True)
            nxt = env.step(k, s, action, params)
            return nxt, (s.obs, nxt.terminated | nxt.truncated)

        return jax.lax.scan(body, start, jax.random.split(key, horizon))[1]

    key = jax.random.key(0)
    together_obs, together_done = jax.jit(jax.vmap(rollout, in_axes=(0, None)))(run.states, key)
    alone = jax.jit(rollout)
    seeds = []
    for i, seed in enumerate(run.seeds):
        obs, done = alone(jax.tree.map(lambda x, i=i: x[i], run.states), key)
        entry = {"seed": seed, **divergence(obs, together_obs[i])}
        entry["length_alone"] = episode_length(done)
        entry["length_vmapped"] = episode_length(together_done[i])
        seeds.append(entry)
    return {
        "run_dir": str(run_dir),
        "algo": run.record["algo"],
        "env": run.env_name,
        "steps": horizon,
        "seeds": seeds,
        "versions": runs.versions(),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m experiments.eval_rounding", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("run_dir", type=Path, help="a directory written by lyajax train")
    p.add_argument("--steps", type=int, help="rollout length (default: the env's time limit)")
    p.add_argument("--out", type=Path, help="JSON file (default RUN_DIR/eval_rounding.json)")
    args = p.parse_args(argv)
    if args.steps is not None and args.steps < 1:
        p.error(f"--steps must be >= 1, got {args.steps}")
    try:
        out = compare(args.run_dir, args.steps)
    except (runs.RunDirError, ValueError) as err:
        p.error(str(err))
    path = args.out or args.run_dir / "eval_rounding.json"
    runs.write_json(path, out)
    for s in out["seeds"]:
        print(
            f"seed {s['seed']}: first difference at step {s['first_step']} "
            f"({s['first_diff']:.1e}), 50 steps later {s['diff_after_50']}; "
            f"length alone {s['length_alone']}, vmapped {s['length_vmapped']}"
        )
    print(f"-> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
