"""Training on the MuJoCo tasks as a user runs it, beside Stable-Baselines3 on gymnasium MuJoCo.

Ours: one ``lyajax train --algo A --env E --seeds 0-(S-1) --steps N`` process per row, with
the command line's own defaults for that env (parallel envs per seed on MJX tasks); the
row records the compile and run seconds the command prints, the process's whole wall time
(imports and compile included: what the goals count) and seed-steps/s = S x N / run seconds.

Peer (``--peer sb3``, its own process): Stable-Baselines3 SAC and PPO with their default
hyperparameters and 256-256 / 64-64 nets on gymnasium's ``HalfCheetah-v5`` (CPU MuJoCo,
one torch thread), ``--sb3-steps`` env steps each; env steps/s = steps / wall. The report
divides our seed-steps/s by SB3's rate of the same algorithm family (SAC for SAC and LSAC,
PPO for PPO and LPPO) in the same file. brax's SAC / PPO are not run here (brax PPO on MJX
ant is the ``onpolicy`` suite). SB3 and torch are optional: without them the peer row says
it was skipped.

    python -m benchmarks.mjx_train --rows ppo:halfcheetah-safe lppo:ant-safe --seeds 10 \\
        --steps 1000000 --out mjx_train.json
    python -m benchmarks.mjx_train --peer sb3 --append --out mjx_train.json

The JSON is rewritten after every row (``--append`` merges with the rows already there).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

from benchmarks import common

_SUMMARY = re.compile(r"compile ([\d.]+) s, run ([\d.]+) s")
SB3_ENV = "HalfCheetah-v5"


def bench_ours(algo: str, env: str, seeds: int, steps: int, sets: list[str]) -> dict:
    """One ``lyajax train`` process; its printed compile / run seconds and its wall time."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "lyajax.cli", "train", "--algo", algo, "--env", env]
        cmd += ["--seeds", f"0-{seeds - 1}", "--steps", str(steps), "--no-progress"]
        cmd += ["--out", f"{tmp}/run", *(x for s in sets for x in ("--set", s))]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    row = {"impl": "lyajax", "algo": algo, "env": env, "seeds": seeds, "steps": steps}
    found = _SUMMARY.search(done.stdout)
    if done.returncode or not found:
        return row | {"failed": (done.stderr or done.stdout).strip().splitlines()[-1:]}
    compile_s, run_s = float(found[1]), float(found[2])
    return row | {
        "compile_s": compile_s, "run_s": run_s, "process_wall_s": wall,
        "env_steps_per_s": seeds * steps / max(run_s, 1e-9),
    }  # fmt: skip


def bench_sb3(algo: str, steps: int) -> dict:
    """SB3 ``algo`` (sac / ppo) on gymnasium HalfCheetah-v5 for ``steps`` env steps."""
    row = {"impl": "sb3", "algo": algo, "env": SB3_ENV, "seeds": 1, "steps": steps}
    try:
        import gymnasium as gym
        import stable_baselines3 as sb3
        import torch
    except ImportError as e:
        return row | {"skipped": f"not installed: {e.name}"}
    torch.set_num_threads(1)
    cls = {"sac": sb3.SAC, "ppo": sb3.PPO}[algo]
    nets = [256, 256] if algo == "sac" else [64, 64]
    extra = {"learning_starts": 1000} if algo == "sac" else {}
    kwargs = dict(policy_kwargs={"net_arch": nets}, device="cpu", seed=0, verbose=0, **extra)
    model = cls("MlpPolicy", gym.make(SB3_ENV), **kwargs)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    return row | {"wall_s": wall, "env_steps_per_s": steps / wall, "torch_threads": 1,
                  "sb3_version": common.package_version("stable-baselines3")}  # fmt: skip


def _write(path: str, args: argparse.Namespace, rows: list[dict]) -> None:
    record = {"environment": common.environment_record(), "args": vars(args), "rows": rows}
    common.write_json(path, record)


def _load_rows(path: str) -> list[dict]:
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return json.load(f).get("rows", [])


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--rows", nargs="*", default=["sac:halfcheetah-safe", "ppo:halfcheetah-safe"],
                   help="ALGO:ENV pairs, one lyajax train process each")  # fmt: skip
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--steps", type=int, default=1_000_000, help="env steps per seed")
    p.add_argument("--set", dest="sets", action="append", default=[], help="lyajax train --set")
    p.add_argument("--peer", choices=("skip", "sb3"), default="skip")
    p.add_argument("--sb3-algos", default="sac,ppo")
    p.add_argument("--sb3-steps", type=int, default=20_000)
    p.add_argument("--append", action="store_true", help="merge with the rows in --out")
    args = p.parse_args(argv)
    pairs = [r.split(":", 1) for r in args.rows]
    if any(len(pair) != 2 for pair in pairs):
        p.error(f"--rows: ALGO:ENV pairs, got {args.rows}")
    rows = _load_rows(args.out) if args.append else []
    for algo, env in pairs:
        rows.append(bench_ours(algo, env, args.seeds, args.steps, args.sets))
        print(json.dumps(rows[-1]), flush=True)
        _write(args.out, args, rows)
    if args.peer == "sb3":
        for algo in args.sb3_algos.split(","):
            rows.append(bench_sb3(algo, args.sb3_steps))
            print(json.dumps(rows[-1]), flush=True)
            _write(args.out, args, rows)
    _write(args.out, args, rows)


if __name__ == "__main__":
    main()
