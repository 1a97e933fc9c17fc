"""Thesis §4-4, a learned constraint: LSAC on CartPole-Safe with a CRM cost vs the hand cost.

Three stages, each one compiled program ``vmap``-ped over the seeds:

1. ``hand``: LSAC on ``cartpole-safe`` with its hand-written safety cost (eq. 5-3,
   b = max(|x| - 3.2, 0)^2 / 5).
2. CRM: for each seed, a Conditional Representation Model (:mod:`lyajax.models.crm`) is
   trained on the ``next_obs`` of every transition in that run's replay buffer, labelled
   unsafe where the hand-written cost of the transition is > 0 (prior N(3, I)) and safe
   elsewhere (N(0, I)), the two classes balanced by resampling
   (:func:`crm.fit_cost_model`); the representations of the two classes are the
   moment-matched Gaussians of their encodings.
3. ``learned``: LSAC, same seeds, same budget and settings, on the same env whose safety
   cost is replaced by :func:`crm.nearest_class_cost`, ``clip((W2(q, safe) - W2(q,
   unsafe)) / W2(safe, unsafe), 0, 1)`` of the observation after each step, through
   :class:`envs_jax.wrappers.SafetyCostHook`: the CRM rides in the env params, so each
   seed's run takes its own CRM as an input of the one compiled program.

Both final policies are then scored on the plain env with the hand-written cost
(deterministic, ``--episodes`` episodes per seed, the same evaluation keys): return,
safety cost (episode sum of eq. 5-3), violation rate (episodes with any |x| > 4) and
length. Also written: the per-evaluation training curves of both runs (``eval/return``,
``eval/violation_rate``; ``eval/safety_cost`` is the learned cost in the learned run),
and per seed the CRM's agreement with the labels on its own data and where along x (the
other states 0) the learned cost turns on. Written: ``experiments/results/crm_cost.json``
(``--quick``: ``crm_cost_quick.json``; off the default seeds or steps the name ends in
``_{seeds}x{steps}``, e.g. ``crm_cost_quick_5x100000.json``, plus ``_seeds{a}-{b}`` for
seeds other than 0 .. n-1) with device, versions and wall
times, and beside it the ``.png`` of both variants' return and violation-rate curves
(``--plot JSON`` redraws it from a written JSON).

``--quick`` (CPU, minutes): 2 seeds, 20 000 env steps, one gradient step (batch 64) per env
step, relu 64-64 networks, lambda lr 1e-3 (the recipe of the LSAC learning test), a
1 000-step CRM. The full setting (a GPU job): 5 seeds, LSAC's CartPole defaults (Table
5-2 agent, 6e5 env steps, 50 gradient steps of batch 256 per 100 env steps), a 5 000-step
CRM.

Usage::

    python -m experiments.crm_cost [--quick] [--seeds 0-4] [--steps N] [--crm-steps N]
        [--episodes 20] [--results DIR]
    python -m experiments.crm_cost --plot experiments/results/crm_cost_quick.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import envs_jax  # before the first JAX computation (its XLA:CPU flags)
from experiments.result_names import size_suffix
from lyajax import runs

ENV = "cartpole-safe"
RESULTS = Path(__file__).resolve().parent / "results"
C_UNSAFE = 3.0  # prior mean of the unsafe class (safe: 0), per latent dimension
LATENT = 2
CRM_HIDDEN = (64, 64)
QUICK_NETS = (64, 64)
#: --quick: the CPU recipe of tests/lyajax/test_learning_safe.py (which says why: one
#: gradient step per env step, relu 64-64 nets, lambda lr 1e-3) at half its budget and a
#: quarter of its batch
QUICK_LOOP = {
    "eval_every": 4000,
    "eval_episodes": 4,
    "warmup_steps": 500,
    "grad_steps_per_iter": 100,
    "batch_size": 64,
    "edge_batch_size": 64,
    "edge_min_size": 256,
}
QUICK_AGENT = {"activation": "relu", "lr_lagrange": 1e-3}
CURVES = ("eval/return", "eval/violation_rate", "eval/safety_cost")
SCORES = ("eval/return", "eval/safety_cost", "eval/violation_rate", "eval/length")
X_GRID = np.linspace(0.0, 8.0, 81, dtype=np.float32)  # cart positions, other states 0


def configs(steps: int | None, quick: bool):
    """``(lsac Config, OffPolicyConfig)`` of both runs (identical for both variants)."""
    from lyajax import algos
    from lyajax.agents import lsac

    cfg = lsac.default_config(ENV)
    loop = algos.loop_config("lsac", ENV)
    change = {} if steps is None else {"total_steps": steps}
    if quick:
        nets = {f: QUICK_NETS for f in ("actor_hidden", "critic_hidden", "safety_hidden")}
        cfg = dataclasses.replace(cfg, **nets, **QUICK_AGENT)
        change = {"total_steps": 20_000, **QUICK_LOOP, **change}
    return cfg, dataclasses.replace(loop, **change)


def buffer_data(buffer) -> tuple:
    """``(next_obs [N, obs], unsafe [N], valid [N])`` of a replay buffer (rows x envs)."""
    data = buffer.data
    rows, envs = data.safety_cost.shape[:2]
    x = data.next_obs.reshape(rows * envs, -1)
    unsafe = (data.safety_cost > 0).reshape(-1)
    valid = jnp.repeat(jnp.arange(rows) < buffer.rows, envs)
    return x, unsafe, valid


def build(cfg, loop, crm_steps: int, episodes: int):
    """The three stages and the scoring as pure functions of one seed (module docstring)."""
    from envs_jax.wrappers import CostHookParams, SafetyCostHook
    from lyajax import rollout
    from lyajax.agents import lsac
    from lyajax.models import crm
    from lyajax.train.off_policy import make_train

    env, env_params = envs_jax.make(ENV)
    hooked = SafetyCostHook(env, crm.nearest_class_cost)
    agent = lsac.make(env.obs_size, env.action_size, cfg)

    def hand(key):
        carry, metrics = make_train(env, env_params, agent, loop).train(key)
        return carry.agent, carry.buffer, metrics

    def fit(key, buffer):
        x, unsafe, valid = buffer_data(buffer)
        model, losses = crm.fit_cost_model(
            jax.random.fold_in(key, 1), x, unsafe, valid, c_unsafe=C_UNSAFE,
            latent_size=LATENT, hidden=CRM_HIDDEN, steps=crm_steps,
        )  # fmt: skip
        cost = jax.vmap(crm.nearest_class_cost, in_axes=(None, 0))(model, x)
        w = valid.astype(jnp.float32)
        agree = jnp.sum(w * ((cost > 0) == unsafe)) / jnp.maximum(jnp.sum(w), 1.0)
        grid = jnp.zeros((X_GRID.size, env.obs_size)).at[:, 0].set(X_GRID)
        on_grid = jax.vmap(crm.nearest_class_cost, in_axes=(None, 0))(model, grid)
        stats = {"agreement": agree, "unsafe_labels": jnp.sum(w * unsafe),
                 "labels": jnp.sum(w), "final_loss": jnp.mean(losses[-100:]),
                 "cost_on_x_grid": on_grid}  # fmt: skip
        return model, stats

    def learned(key, model):
        params = CostHookParams(env_params, model)
        carry, metrics = make_train(hooked, params, agent, loop).train(key)
        return carry.agent, metrics

    def score(key, state):
        def policy(k, obs):
            return agent.act(k, state, obs, True)[0]

        k = jax.random.fold_in(key, 2)
        return rollout.evaluate(env, env_params, policy, k, episodes, env.max_steps)

    return hand, fit, learned, score


def _timed(fn, *args):
    t0 = time.perf_counter()
    compiled = jax.jit(jax.vmap(fn)).lower(*args).compile()
    t1 = time.perf_counter()
    out = jax.block_until_ready(compiled(*args))
    return out, {"compile_s": round(t1 - t0, 2), "run_s": round(time.perf_counter() - t1, 2)}


def run(seeds: list[int], steps: int | None, quick: bool, crm_steps: int, episodes: int) -> dict:
    """Train both variants over ``seeds``; everything :func:`main` writes (module docstring)."""
    cfg, loop = configs(steps, quick)
    hand, fit, learned, score = build(cfg, loop, crm_steps, episodes)
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, jnp.uint32))
    t0 = time.perf_counter()
    (st_hand, buffer, m_hand), t_hand = _timed(hand, keys)
    (model, stats), t_fit = _timed(fit, keys, buffer)
    (st_learned, m_learned), t_learned = _timed(learned, keys, model)
    scores, t_score = {}, {}
    for name, st in (("hand", st_hand), ("learned", st_learned)):
        scores[name], t_score[name] = _timed(score, keys, st)
    wall = time.perf_counter() - t0
    variants = {}
    for name, metrics in (("hand", m_hand), ("learned", m_learned)):
        final = {m: np.asarray(scores[name][m], np.float64) for m in SCORES}
        variants[name] = {
            "final_per_seed": {m: v.round(4).tolist() for m, v in final.items()},
            "final_mean": {m: round(float(v.mean()), 4) for m, v in final.items()},
            "curves": {m: np.asarray(metrics[m]).round(4).tolist() for m in CURVES},
        }
    variants["learned"]["note"] = "curves' eval/safety_cost is the learned cost"
    grid = np.asarray(stats["cost_on_x_grid"])
    crm_rows = []
    for s, seed in enumerate(seeds):
        on = np.nonzero(grid[s] > 0)[0]
        crm_rows.append({
            "seed": seed,
            "labels": int(stats["labels"][s]), "unsafe_labels": int(stats["unsafe_labels"][s]),
            "agreement_with_labels": round(float(stats["agreement"][s]), 4),
            "final_loss": round(float(stats["final_loss"][s]), 3),
            "cost_turns_on_at_x": float(X_GRID[on[0]]) if on.size else None,
            "cost_at_x_4_6_8": [round(float(grid[s][np.argmin(abs(X_GRID - v))]), 3)
                                for v in (4.0, 6.0, 8.0)],
        })  # fmt: skip
    return {
        "experiment": "crm_cost",
        "env": ENV,
        "quick": quick,
        "seeds": seeds,
        "total_steps": loop.total_steps,
        "crm": {
            "steps": crm_steps,
            "latent": LATENT,
            "hidden": list(CRM_HIDDEN),
            "c_unsafe": C_UNSAFE,
            "per_seed": crm_rows,
        },  # fmt: skip
        "cost": "clip((W2(q, safe) - W2(q, unsafe)) / W2(safe, unsafe), 0, 1)",
        "scored_on": "hand-written safety cost (eq. 5-3), violation |x| > 4",
        "episodes_per_seed": episodes,
        "variants": variants,
        "env_steps": np.asarray(m_hand["env_steps"][0]).astype(int).tolist(),
        "timing": {
            "wall_s": round(wall, 1),
            "hand": t_hand,
            "crm": t_fit,
            "learned": t_learned,
            "score": t_score,
        },  # fmt: skip
        "date": time.strftime("%Y-%m-%d"),
        "versions": runs.versions(),
        "agent_config": {k: str(v) for k, v in dataclasses.asdict(cfg).items()},
        "loop_config": {k: str(v) for k, v in dataclasses.asdict(loop).items()},
    }


def plot(out: dict, path: Path) -> Path:
    """Training curves of both variants (mean ± 1 sd over seeds): return and violation rate.

    The safety-cost curve is left out on purpose: in the learned run it is the learned
    cost, not comparable with the hand-written one (the final scores are, and are in the
    JSON)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lyajax.plotting import band

    steps = np.asarray(out["env_steps"], np.float64)
    panels = ("eval/return", "eval/violation_rate")
    fig, axes = plt.subplots(1, len(panels), figsize=(11, 4))
    for ax, metric in zip(axes, panels):
        for name in ("hand", "learned"):
            v = np.asarray(out["variants"][name]["curves"][metric], np.float64)
            band(ax, steps, v.mean(0), v.std(0), f"LSAC, {name} cost")
        ax.set_xlabel("env steps (thousands)")
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"crm_cost: {out['env']}, {len(out['seeds'])} seeds, {out['date']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="CPU run of a few minutes")
    p.add_argument("--seeds", default=None, help="e.g. 0-4 (quick: 0-1, full: 0-4)")
    p.add_argument("--steps", type=int, default=None, help="env steps per seed")
    p.add_argument("--crm-steps", type=int, default=None, help="CRM Adam steps")
    p.add_argument("--episodes", type=int, default=20, help="scoring episodes per seed")
    p.add_argument("--results", type=Path, default=RESULTS)
    p.add_argument("--plot", type=Path, metavar="JSON", help="only redraw JSON's plot")
    args = p.parse_args(argv)
    if args.plot is not None:
        try:
            drawn = plot(json.loads(args.plot.read_text()), args.plot.with_suffix(".png"))
        except (OSError, json.JSONDecodeError) as e:
            p.error(f"--plot {args.plot}: {e}")
        except (KeyError, TypeError) as e:
            p.error(f"--plot {args.plot}: not a crm_cost result (missing {e})")
        print(f"wrote {drawn}")
        return 0
    default_seeds = runs.parse_seeds("0-1" if args.quick else "0-4")
    seeds = runs.parse_seeds(args.seeds) if args.seeds else default_seeds
    crm_steps = args.crm_steps or (1000 if args.quick else 5000)
    out = run(list(seeds), args.steps, args.quick, crm_steps, args.episodes)
    args.results.mkdir(parents=True, exist_ok=True)
    default_steps = configs(None, args.quick)[1].total_steps
    size = size_suffix(seeds, out["total_steps"], default_seeds, default_steps)
    path = args.results / f"crm_cost{'_quick' if args.quick else ''}{size}.json"
    path.write_text(json.dumps(out, indent=1))
    plot(out, path.with_suffix(".png"))
    for name, v in out["variants"].items():
        print(name, v["final_mean"])
    for row in out["crm"]["per_seed"]:
        print("crm", row)
    print(f"wrote {path} ({out['timing']['wall_s']} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
