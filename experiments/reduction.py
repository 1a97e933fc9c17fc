"""Thesis chapter 7, policy network reduction: DDPG on CartPole with a group-lasso actor.

Setup of chapter 7 §3: DDPG, actor 4-256-256-256-128-1, continuous CartPole stabilised in
the middle (``cartpole-cost``), group lasso on the middle three weight matrices
(:mod:`lyajax.reduction`: proximal step after each actor step, exact zeros). The thesis
reports compression ratios (zero weights / weights) of 50.56 / 46.17 / 83.62 % for the
three layers "almost without any performance degradation", and gives neither lambda1,
lambda2 nor the training budget; ours are options (defaults below, recorded in the JSON).
A group's total shrinkage over a run is about lr x lambda x gradient steps; measured on the
2-core CPU box (2026-12-16, jax 0.10.2, one seed, 10 000 env steps = 4 500 gradient steps,
lambda = 1, i.e. 1.35): 9.77 / 22.83 / 30.13 % zeros, final cost 67.4 against 44.7
uncompressed, both balancing the whole 250 steps. The default lambda = 0.1 gives about 1.5
over the default 100 000 steps (49 500 gradient steps); it is a starting point, not tuned.

One compiled program trains both variants -- the uncompressed actor (lambda = 0, 0) and
the group-lasso one -- over every seed (``vmap`` over variants x seeds; the penalties are
part of the agent state). Written: ``experiments/results/reduction.json`` (``--quick``:
``reduction_quick.json``; per variant and seed the final evaluation's return, cost and
length, the per-layer compression ratios, device, versions, wall time, config) and
``reduction.png``: |W| of the fourth layer (256 x 128, the thesis's Figure 2) of seed 0,
uncompressed beside compressed, exact zeros white.

Not resumable: one call trains everything (the full default is a single GPU job).

Usage::

    python -m experiments.reduction [--quick] [--seeds 0-4] [--steps 100000]
        [--lambdas 0.1,0.1] [--results DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from lyajax import reduction, runs

ENV = "cartpole-cost"
ACTOR = (256, 256, 256, 128)
THESIS_RATIOS = (50.56, 46.17, 83.62)  # % zero weights of the middle three layers (ch. 7)
RESULTS = Path(__file__).resolve().parent / "results"
METRICS = ("eval/return", "eval/cost", "eval/length")


def build(steps: int, quick: bool):
    """``(trainer, agent_config, train_config)`` of the DDPG run with the group-lasso wrapper."""
    import envs_jax
    from lyajax import algos
    from lyajax.agents import ddpg
    from lyajax.train.off_policy import make_train

    env, params = envs_jax.make(ENV, **({"max_steps": 100} if quick else {}))
    agent_cfg = dataclasses.replace(ddpg.default_config(ENV), actor_hidden=ACTOR)
    loop = algos.loop_config("ddpg", ENV)
    change = {"total_steps": steps}
    if quick:
        change |= {"eval_every": steps // 2, "eval_episodes": 2, "warmup_steps": 200,
                   "grad_steps_per_iter": 5, "batch_size": 32}  # fmt: skip
    loop = dataclasses.replace(loop, **change)
    agent = reduction.with_group_lasso(ddpg.make(env.obs_size, env.action_size, agent_cfg), (0, 0))
    return make_train(env, params, agent, loop), agent_cfg, loop


def run(trainer, seeds: list[int], lambdas: tuple[float, float]) -> tuple[dict, list, dict]:
    """Train variants ``[(0, 0), lambdas]`` x seeds in one program.

    Returns:
        ``(metrics {name: [V, S, num_evals]}, actors [V][S] layer lists, timing)``.
    """
    lam = jnp.asarray([[0.0, 0.0], list(lambdas)], jnp.float32)
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, jnp.uint32))

    def one(lm, key):
        carry = trainer.init(key)
        carry = carry._replace(agent=carry.agent._replace(lambdas=lm))
        carry, metrics = trainer.run(carry, trainer.num_evals)
        return carry.agent.actor, metrics

    program = jax.vmap(jax.vmap(one, in_axes=(None, 0)), in_axes=(0, None))
    t0 = time.perf_counter()
    compiled = jax.jit(program).lower(lam, keys).compile()
    t1 = time.perf_counter()
    actors, metrics = jax.block_until_ready(compiled(lam, keys))
    t2 = time.perf_counter()
    metrics = {k: np.asarray(v) for k, v in metrics.items()}
    actors = jax.tree.map(np.asarray, actors)
    return metrics, actors, {"compile_s": t1 - t0, "run_s": t2 - t1}


def summarise(metrics: dict, actors: list, seeds: list[int], lambdas) -> dict:
    """Per variant: per-seed final evaluation and compression ratios, and their means."""
    out = {}
    names = ("uncompressed", "group_lasso")
    for v, name in enumerate(names):
        per_seed = []
        for s, seed in enumerate(seeds):
            layers = [{"w": layer["w"][v, s]} for layer in actors]
            ratios = [float(r) for r in reduction.compression(layers)]
            row = {"seed": seed, "compression_per_layer": ratios}
            row |= {m: float(metrics[m][v, s, -1]) for m in METRICS if m in metrics}
            per_seed.append(row)
        mean = {m: float(np.mean([r[m] for r in per_seed])) for m in METRICS if m in metrics}
        comp = np.mean([r["compression_per_layer"] for r in per_seed], 0)
        out[name] = {
            "lambdas": [0.0, 0.0] if v == 0 else list(lambdas),
            "seeds": per_seed,
            "mean": mean,
            "compression_middle_pct": [round(100 * float(c), 2) for c in comp[1:-1]],
        }
    return out


def plot(path: Path, actors: list) -> Path:
    """|W| of the fourth layer, seed 0: uncompressed and compressed (zeros white)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    for v, (ax, title) in enumerate(zip(axes, ("uncompressed", "group lasso"), strict=True)):
        w = np.abs(actors[3]["w"][v, 0])
        masked = np.ma.masked_where(w == 0.0, w)
        cmap = plt.get_cmap("viridis").with_extremes(bad="white")
        im = ax.imshow(masked, cmap=cmap, aspect="auto", interpolation="nearest")
        ax.set(title=f"{title}: |W| of layer 4 ({w.shape[0]}x{w.shape[1]}), "
               f"{100 * np.mean(w == 0):.1f}% zero", xlabel="unit j (column)",
               ylabel="input i (row)")  # fmt: skip
        fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="CPU smoke size (tests)")
    p.add_argument("--seeds", help="default 0-4 (quick: 0-1)")
    p.add_argument("--steps", type=int, help="env steps per seed (default 100000; quick 1000)")
    p.add_argument("--lambdas", help="lambda1,lambda2 (default 0.1,0.1; quick 150,150)")
    p.add_argument("--results", type=Path, default=RESULTS, help="output directory")
    args = p.parse_args(argv)
    seeds = runs.parse_seeds(args.seeds or ("0-1" if args.quick else "0-4"))
    steps = args.steps or (1000 if args.quick else 100_000)
    text = args.lambdas or ("150,150" if args.quick else "0.1,0.1")
    try:
        lambdas = tuple(float(x) for x in text.split(","))
    except ValueError:
        lambdas = ()
    if len(lambdas) != 2 or not all(np.isfinite(x) and x >= 0 for x in lambdas):
        p.error(f"--lambdas {text!r}: two finite numbers >= 0, e.g. 0.05,0.05")
    t0 = time.perf_counter()
    trainer, agent_cfg, loop = build(steps, args.quick)
    metrics, actors, timing = run(trainer, seeds, lambdas)
    variants = summarise(metrics, actors, seeds, lambdas)
    stem = "reduction_quick" if args.quick else "reduction"
    args.results.mkdir(parents=True, exist_ok=True)
    record = {
        "experiment": "thesis chapter 7, policy network reduction (DDPG, CartPole)",
        "env": ENV, "actor": [4, *ACTOR, 1], "steps_per_seed": steps, "seeds": seeds,
        "quick": args.quick, "thesis_compression_middle_pct": list(THESIS_RATIOS),
        "exact_zeros": "proximal block soft-thresholding after each actor step (lyajax.reduction)",
        "variants": variants, "timing": timing | {"wall_s": time.perf_counter() - t0},
        "config": {"agent": dataclasses.asdict(agent_cfg), "train": dataclasses.asdict(loop)},
        "versions": runs.versions(), "date": time.strftime("%Y-%m-%d"),
    }  # fmt: skip
    runs.write_json(args.results / f"{stem}.json", record)
    plot(args.results / f"{stem}.png", actors)
    for name, v in variants.items():
        print(f"{name:13s} lambdas {v['lambdas']}: {v['mean']}, "
              f"compression of the middle layers {v['compression_middle_pct']} %")  # fmt: skip
    print(f"thesis: {list(THESIS_RATIOS)} %; compile {timing['compile_s']:.1f} s, "
          f"run {timing['run_s']:.1f} s -> {args.results / stem}.json")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
