"""PPO / LPPO training throughput on ``pong-safe``: end-to-end env steps/s on one device.

What is timed: the trainer ``lyajax train`` builds (``lyajax.builder.build``, the agents'
``pong-safe`` defaults: Nature CNN, categorical policy, Table 5-1 Pong-Safe column), run as
one compiled ``trainer.run(carry, chunks)`` call per repeat, each continuing from the
previous call's carry. A chunk is ``--iters`` iterations of ``--envs`` envs x ``--unroll``
steps (rollout with the CNN policy, GAE, 4 epochs x 4 minibatches of Adam) followed by one
evaluation that is kept negligible (1 episode of 8 steps), so

    env steps/s = seeds x chunks x iters x envs x unroll / call seconds

is the rate of collecting AND learning (not the env alone: ``benchmarks.pong_env``).
Compile time is reported apart. Rows: one per ``--algo`` x ``--envs`` value;
``--seeds S`` vmaps S independent seeds in the program (as ``lyajax train --seeds``).

    python -m benchmarks.pong_train --algo ppo,lppo --envs 8,64,256 \\
        --out benchmarks/results/pong_train_<device>.json

Writes JSON (device and versions from ``environment_record()``, the config, one row per
cell; rewritten after every cell) and prints a Markdown table. No GPU numbers have been
recorded yet; on CPU it is only a smoke test (``--envs 2 --unroll 8 --iters 1``).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import jax

from benchmarks import common
from lyajax import builder

EVAL_SETS = ("eval_episodes=1", "eval_max_steps=8")


def build(algo: str, env: str, envs: int, unroll: int, iters: int, chunks: int):
    """The ``lyajax train`` trainer of ``algo`` on ``env`` with this loop (see docstring)."""
    per_chunk = envs * unroll * iters
    sets = [f"num_envs={envs}", f"unroll_length={unroll}", f"eval_every={per_chunk}"]
    return builder.build(algo, env, [*sets, *EVAL_SETS], steps=per_chunk * chunks)


def bench(algo: str, env: str, envs: int, unroll: int, iters: int, chunks: int, seeds: int,
          repeats: int) -> dict[str, Any]:  # fmt: skip
    """One cell: compile ``run(carry, chunks)`` over ``seeds`` vmapped seeds, then time it."""
    built = build(algo, env, envs, unroll, iters, chunks)
    tr = built.trainer
    carry = jax.jit(jax.vmap(tr.init))(jax.random.split(jax.random.key(0), seeds))
    run = jax.vmap(lambda c: tr.run(c, chunks))
    timing = common.time_compiled(run, (carry,), repeats=repeats, feed=lambda args, out: (out[0],))
    metrics = timing.pop("out")[1]
    steps = seeds * chunks * tr.steps_per_eval
    return {
        "impl": "lyajax", "algo": algo, "env": env, "device": common.device_tag(),
        "seeds": seeds, "envs": envs, "unroll": unroll, "iters_per_chunk": iters,
        "chunks_per_call": chunks, "env_steps_per_call": steps,
        "compile_s": timing["compile_s"], "first_call_s": timing["first_call_s"],
        "call_s": timing["call_s"], "call_s_median": timing["call_s_median"],
        "env_steps_per_s": steps / timing["call_s_median"],
        "final_train_loss": float(metrics["train/loss"][..., -1].mean()),
    }  # fmt: skip


def render(rows: list[dict[str, Any]]) -> str:
    keys = ("algo", "device", "seeds", "envs", "unroll", "env_steps_per_s", "compile_s")
    header = ["algo", "device", "seeds", "envs", "unroll", "env steps/s", "compile s"]
    return common.markdown_table([[r[k] for k in keys] for r in rows], header)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--algo", default="ppo", help="comma list of ppo, lppo, sppo")
    p.add_argument("--env", default="pong-safe", help="pong or pong-safe")
    p.add_argument("--envs", default="8", help="comma list of parallel envs per seed")
    p.add_argument("--unroll", type=int, default=128, help="steps per env per update (code)")
    p.add_argument("--iters", type=int, default=10, help="updates per chunk")
    p.add_argument("--chunks", type=int, default=1, help="chunks per timed call")
    p.add_argument("--seeds", type=int, default=1, help="vmapped seeds")
    p.add_argument("--repeats", type=int, default=3, help="timed calls per cell")
    p.add_argument("--out", default=None, help="JSON path (default results/pong_train_<dev>)")
    args = p.parse_args(argv)
    algos = [a for a in args.algo.split(",") if a]
    bad = [a for a in algos if a not in ("ppo", "lppo", "sppo")]
    if bad or args.env not in ("pong", "pong-safe"):
        p.error(f"--algo in ppo, lppo, sppo and --env in pong, pong-safe; got {args}")
    if min(args.unroll, args.iters, args.chunks, args.seeds, args.repeats) < 1:
        p.error("--unroll, --iters, --chunks, --seeds and --repeats must be >= 1")
    envs = common.parse_int_list(args.envs, "--envs")
    out = args.out or f"benchmarks/results/pong_train_{common.device_tag()}.json"
    record = {"benchmark": "pong_train", "environment": common.environment_record(),
              "config": vars(args) | {"eval_sets": list(EVAL_SETS)}, "results": []}  # fmt: skip
    for algo in algos:
        for n in envs:
            row = bench(
                algo, args.env, n, args.unroll, args.iters, args.chunks, args.seeds, args.repeats
            )
            record["results"].append(row)
            common.write_json(out, record)  # after every cell: a killed job keeps what it measured
            print(f"{algo} envs {n}: {row['env_steps_per_s']:.4g} env steps/s", file=sys.stderr)
    return common.finish(out, record, render(record["results"]))


if __name__ == "__main__":
    main()
