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

``--lambdas`` takes one or several group-lasso settings, comma-separated: ``v`` is
lambda1 = lambda2 = v, ``a:b`` is lambda1 = a, lambda2 = b (``0.1,1`` trains two settings,
``0.1:0.2`` one; a repeated setting counts once, so the former one-pair form ``v,v`` still
means lambda1 = lambda2 = v). One compiled program trains the uncompressed actor (lambda =
0, 0) and every requested setting over every seed (``vmap`` over variants x seeds; the
penalties are traced, part of the agent state), so the baseline is trained once however
many settings are asked for. Written per setting ``a:b``:
``experiments/results/reduction_lam{a}_{b}.json`` (``--quick``: ``reduction_quick_lam...``;
the uncompressed and that group-lasso variant: per seed the final evaluation's return,
cost and length and the per-layer compression ratios, the evaluation curves, device,
versions, wall time, config) and ``reduction_lam{a}_{b}.png``: |W| of the fourth layer
(256 x 128, the thesis's Figure 2) of seed 0, uncompressed beside compressed, exact zeros
white. Off the default seeds or steps the names end in ``_{seeds}x{steps}``
(``reduction_lam1_1_3x10000.json``: 3 seeds x 10 000 steps), plus ``_seeds{a}-{b}`` when
the seeds are not 0 .. n-1 (``reduction_lam0.1_0.1_2x100000_seeds3-4.json``), so a smaller
run never overwrites the default one, nor a run on other seeds.

Not resumable: one call trains everything (the full default is a single GPU job).

Usage::

    python -m experiments.reduction [--quick] [--seeds 0-4] [--steps 100000]
        [--lambdas 0.1,1,0.1:0.5] [--results DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from experiments.result_names import size_suffix
from lyajax import reduction, runs

ENV = "cartpole-cost"
ACTOR = (256, 256, 256, 128)
THESIS_RATIOS = (50.56, 46.17, 83.62)  # % zero weights of the middle three layers (ch. 7)
RESULTS = Path(__file__).resolve().parent / "results"
METRICS = ("eval/return", "eval/cost", "eval/length")
EXACT_ZEROS = "proximal block soft-thresholding after each actor step (lyajax.reduction)"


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


def parse_lambdas(text: str) -> list[tuple[float, float]]:
    """``"0.1,1,0.1:0.5"`` -> ``[(0.1, 0.1), (1.0, 1.0), (0.1, 0.5)]``: comma-separated
    settings, ``v`` for lambda1 = lambda2 = v, ``a:b`` for lambda1 = a, lambda2 = b; repeats
    dropped (first kept).

    Raises:
        ValueError: malformed entry, a value not finite or < 0, or ``0:0`` (the
            uncompressed baseline, always trained).
    """
    out: list[tuple[float, float]] = []
    for entry in str(text).split(","):
        parts = entry.strip().split(":")
        try:
            pair = tuple(float(x) for x in parts)
        except ValueError:
            pair = ()
        if len(pair) == 1:
            pair = pair * 2
        if len(pair) != 2 or not all(np.isfinite(x) and x >= 0 for x in pair):
            raise ValueError(f"{entry!r}: a number >= 0 or a pair lambda1:lambda2, e.g. 0.1:0.2")
        if pair == (0.0, 0.0):
            raise ValueError(f"{entry!r}: 0:0 is the uncompressed baseline, trained anyway")
        if pair not in out:
            out.append(pair)
    return out


def tag(lambdas: tuple[float, float]) -> str:
    """``(1.0, 1.0)`` -> ``"lam1_1"``, ``(0.1, 0.2)`` -> ``"lam0.1_0.2"`` (file-name part)."""
    return f"lam{lambdas[0]:g}_{lambdas[1]:g}"


def run(trainer, seeds: list[int], lambdas: list[tuple[float, float]]) -> tuple[dict, list, dict]:
    """Train variants ``[(0, 0), *lambdas]`` x seeds in one program.

    Returns:
        ``(metrics {name: [V, S, num_evals]}, actors [V][S] layer lists, timing)``, V =
        ``1 + len(lambdas)``.
    """
    lam = jnp.asarray([[0.0, 0.0], *[list(pair) for pair in lambdas]], jnp.float32)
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
    p.add_argument("--lambdas", help="settings, comma-separated: v (lambda1 = lambda2 = v) or "
                   "a:b (lambda1 = a, lambda2 = b); default 0.1, quick 150")  # fmt: skip
    p.add_argument("--results", type=Path, default=RESULTS, help="output directory")
    args = p.parse_args(argv)
    default_seeds = runs.parse_seeds("0-1" if args.quick else "0-4")
    default_steps = 1000 if args.quick else 100_000
    seeds = runs.parse_seeds(args.seeds) if args.seeds else default_seeds
    steps = args.steps or default_steps
    size = size_suffix(seeds, steps, default_seeds, default_steps)
    text = args.lambdas or ("150" if args.quick else "0.1")
    try:
        lambdas = parse_lambdas(text)
    except ValueError as e:
        p.error(f"--lambdas {e}")
    t0 = time.perf_counter()
    trainer, agent_cfg, loop = build(steps, args.quick)
    metrics, actors, timing = run(trainer, seeds, lambdas)
    timing |= {"wall_s": time.perf_counter() - t0, "variants_in_program": 1 + len(lambdas),
               "seeds_in_program": len(seeds)}  # fmt: skip
    stem = "reduction_quick" if args.quick else "reduction"
    args.results.mkdir(parents=True, exist_ok=True)
    settings = ",".join(f"{a:g}:{b:g}" for a, b in lambdas)
    for k, pair in enumerate(lambdas, 1):
        sel = [0, k]  # the shared baseline and this setting
        mk = {m: v[sel] for m, v in metrics.items()}
        ak = [{name: w[sel] for name, w in layer.items()} for layer in actors]
        variants = summarise(mk, ak, seeds, pair)
        record = {
            "experiment": "thesis chapter 7, policy network reduction (DDPG, CartPole)",
            "command": f"experiments.reduction --lambdas {settings}: variants (0, 0) and "
                       f"{settings} x seeds in one vmapped program",
            "env": ENV, "actor": [4, *ACTOR, 1], "steps_per_seed": steps, "seeds": seeds,
            "quick": args.quick, "thesis_compression_middle_pct": list(THESIS_RATIOS),
            "exact_zeros": EXACT_ZEROS, "variants": variants, "timing": timing,
            "config": {"agent": dataclasses.asdict(agent_cfg), "train": dataclasses.asdict(loop)},
            "versions": runs.versions(), "date": time.strftime("%Y-%m-%d"),
            "eval_curves": {"env_steps_per_eval": loop.eval_every,
                            **{m: np.round(v, 3).tolist() for m, v in mk.items() if m in METRICS}},
        }  # fmt: skip
        path = args.results / f"{stem}_{tag(pair)}{size}.json"
        runs.write_json(path, record)
        plot(path.with_suffix(".png"), ak)
        for name, v in variants.items():
            print(f"{name:13s} lambdas {v['lambdas']}: {v['mean']}, "
                  f"compression of the middle layers {v['compression_middle_pct']} %")  # fmt: skip
        print(f"-> {path}")
    print(f"thesis: {list(THESIS_RATIOS)} %; compile {timing['compile_s']:.1f} s, "
          f"run {timing['run_s']:.1f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
