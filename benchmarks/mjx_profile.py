"""Where a training iteration's time goes on an MJX task, measured by taking parts away.

Each row is one ``lyajax train`` process (``benchmarks.mjx_train.bench_ours``: the run
seconds it prints, compile excluded) of the same algorithm, env, seeds and env-step budget,
with one part of the iteration shrunk:

- off-policy (SAC family): ``default``; ``grad_steps_per_iter=1`` (the m = 50 sequential
  gradient steps nearly gone); ``eval_episodes=1`` plus ``eval_every`` x 10 (the evaluation
  nearly gone); ``num_envs=100`` (100 envs x 1 step instead of 20 x 5: fewer sequential
  physics steps per iteration);
- on-policy (PPO family): ``default``; ``num_epochs=1`` (a tenth of the SGD steps);
  ``num_minibatches=4`` (8x fewer, 8x larger SGD steps); ``eval_episodes=1``.

The share of a part is ``1 - run_s(part shrunk) / run_s(default)`` (upper bound of what
removing it could save; parts interact, so shares need not add up). Writes one JSON
(``benchmarks/results/mjx-profile_<card>_<date>.json`` by convention) rewritten per row.

    python -m benchmarks.mjx_profile --rows lsac:halfcheetah-safe lppo:halfcheetah-safe \\
        --seeds 10 --steps 40960 --out mjx_profile.json
"""

from __future__ import annotations

import argparse

from benchmarks import common
from benchmarks.mjx_train import bench_ours

ON_POLICY = ("ppo", "lppo", "sppo", "cpo", "lcpo")
OFF_VARIANTS = {
    "default": [],
    "grad_steps_per_iter=1": ["grad_steps_per_iter=1"],
    "eval nearly off": ["eval_episodes=1", "eval_every=20480"],
    "num_envs=100": ["num_envs=100"],
}
ON_VARIANTS = {
    "default": [],
    "num_epochs=1": ["num_epochs=1"],
    "num_minibatches=4": ["num_minibatches=4"],
    "eval_episodes=1": ["eval_episodes=1"],
}


def variants(algo: str) -> dict:
    """The rows of one algorithm (module docstring)."""
    return ON_VARIANTS if algo in ON_POLICY else OFF_VARIANTS


def shares(rows: list[dict]) -> list[dict]:
    """``share`` of each shrunk part against the same algorithm/env's default row."""
    base = {(r["algo"], r["env"]): r.get("run_s") for r in rows if r["variant"] == "default"}
    for r in rows:
        ref = base.get((r["algo"], r["env"]))
        if ref and r.get("run_s") is not None and r["variant"] != "default":
            r["share"] = 1.0 - r["run_s"] / ref
    return rows


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--rows", nargs="+", default=["lsac:halfcheetah-safe", "lppo:halfcheetah-safe"])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--steps", type=int, default=40960, help="env steps per seed")
    args = p.parse_args(argv)
    rows = []
    for pair in args.rows:
        algo, _, env = pair.partition(":")
        if not env:
            p.error(f"--rows: ALGO:ENV pairs, got {pair!r}")
        for name, sets in variants(algo).items():
            row = bench_ours(algo, env, args.seeds, args.steps, sets) | {"variant": name}
            rows.append(row)
            print(row, flush=True)
            record = {"environment": common.environment_record(), "args": vars(args)}
            common.write_json(args.out, record | {"rows": shares(rows)})


if __name__ == "__main__":
    main()
