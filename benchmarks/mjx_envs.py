"""Throughput of the MJX tasks beside the raw ``mjx.step`` rate and brax's own MJX envs.

For every env name and batch size it times a jitted ``lax.scan`` of ``--steps`` vmapped env
steps (random actions in [-1, 1], no resets) and reports env steps/s, beside:

* ``raw``: ``--steps * frame_skip`` vmapped ``mjx.step`` calls on the *same* ``mjx.Model``
  (same solver options), i.e. the physics limit for that model and card, divided by
  ``frame_skip`` to give env steps/s; ``ratio`` = ours / raw (issue 5 goal: >= 0.8 at 4096);
* ``brax``: brax's own MJX ``ant`` / ``halfcheetah`` env at the same batch, if brax is
  importable (optional; never a dependency of envs_jax).

Compile time (first call) is reported separately from the steady state (best of
``--repeats``). Run on the GPU as ``python -m benchmarks.mjx_envs --out
benchmarks/results/mjx_envs.json``; ``--tiny`` is a CPU smoke run. The JSON is rewritten after
every row, so a job killed by a time limit keeps the rows it finished; ``fetch-reach`` comes
last because its MJX programs (16 convex mesh geoms in contact with floor and table) take
minutes to compile (5.6 CPU-minutes for reset + step on the 2-core CPU; GPU not measured yet). Set
``JAX_DEFAULT_MATMUL_PRECISION`` as recorded in the JSON's ``precision`` field.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp

DEFAULT_ENVS = (
    "halfcheetah-safe",
    "halfcheetah-safe-fast",
    "ant-safe",
    "ant-safe-fast",
    "fetch-reach",
)
BRAX_PEER = {"halfcheetah": "halfcheetah", "ant": "ant"}


def _time(fn, *args, repeats: int) -> tuple[float, float]:
    """(compile+first-run seconds, best steady-state seconds) of ``fn(*args)``."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return first, best


def bench_env(name: str, batch: int, steps: int, repeats: int) -> dict:
    """Our env: vmapped reset once, then a scan of ``steps`` vmapped steps."""
    import envs_jax

    env, params = envs_jax.make(name)
    inner = env.unwrapped
    keys = jax.random.split(jax.random.key(0), batch)
    states = jax.jit(jax.vmap(inner.reset, in_axes=(0, None)))(keys, params)

    @jax.jit
    def run(states, key):
        def body(st, k):
            ka, ks = jax.random.split(k)
            a = jax.random.uniform(ka, (batch, inner.action_size), jnp.float32, -1.0, 1.0)
            ks = jax.random.split(ks, batch)
            st = jax.vmap(inner.step, in_axes=(0, 0, 0, None))(ks, st, a, params)
            return st, st.reward.sum()

        return jax.lax.scan(body, states, jax.random.split(key, steps))

    first, best = _time(run, states, jax.random.key(1), repeats=repeats)
    raw = bench_raw(inner.sim, batch, steps, repeats)
    out = {
        "env": name,
        "batch": batch,
        "steps": steps,
        "compile_s": first - best,
        "env_steps_per_s": batch * steps / best,
        **raw,
    }
    out["ratio_to_raw"] = out["env_steps_per_s"] / raw["raw_env_steps_per_s"]
    return out


def bench_raw(task, batch: int, steps: int, repeats: int) -> dict:
    """``steps * frame_skip`` vmapped ``mjx.step`` on the same model, from the reset pose."""
    from mujoco import mjx

    model = task.model
    data = task.init_data(task.mj_model.qpos0, jnp.zeros(task.mj_model.nv))
    batched = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch, *x.shape)), data)
    n = steps * task.frame_skip

    @jax.jit
    def run(d):
        def body(d, _):
            return jax.vmap(mjx.step, in_axes=(None, 0))(model, d), None

        return jax.lax.scan(body, d, None, length=n)[0].qpos.sum()

    first, best = _time(run, batched, repeats=repeats)
    return {
        "raw_compile_s": first - best,
        "raw_env_steps_per_s": batch * steps / best,
        "frame_skip": task.frame_skip,
    }


def bench_brax(peer: str, batch: int, steps: int, repeats: int) -> dict | None:
    """brax's own MJX env (optional); None if brax is not importable."""
    try:
        from brax import envs as brax_envs
    except Exception:  # noqa: BLE001 - any import failure means "no peer"
        return None
    env = brax_envs.get_environment(peer, backend="mjx")
    keys = jax.random.split(jax.random.key(0), batch)
    states = jax.jit(jax.vmap(env.reset))(keys)

    @jax.jit
    def run(states, key):
        def body(st, k):
            a = jax.random.uniform(k, (batch, env.action_size), jnp.float32, -1.0, 1.0)
            st = jax.vmap(env.step)(st, a)
            return st, st.reward.sum()

        return jax.lax.scan(body, states, jax.random.split(key, steps))

    first, best = _time(run, states, jax.random.key(1), repeats=repeats)
    return {
        "brax_env": peer,
        "brax_compile_s": first - best,
        "brax_env_steps_per_s": batch * steps / best,
    }


def meta() -> dict:
    import mujoco

    return {
        "device": str(jax.devices()[0].device_kind),
        "backend": jax.default_backend(),
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
        "precision": os.environ.get("JAX_DEFAULT_MATMUL_PRECISION", "default"),
    }


def markdown(rows: list[dict]) -> str:
    lines = [
        "| env | batch | env steps/s | raw mjx.step / frame_skip | ratio | brax | compile s |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        brax = f"{r['brax_env_steps_per_s']:.3g}" if "brax_env_steps_per_s" in r else "-"
        lines.append(
            f"| {r['env']} | {r['batch']} | {r['env_steps_per_s']:.3g} | "
            f"{r['raw_env_steps_per_s']:.3g} | {r['ratio_to_raw']:.2f} | {brax} | "
            f"{r['compile_s']:.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=None, help="JSON output path")
    p.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS))
    p.add_argument("--batches", nargs="+", type=int, default=[1024, 4096, 16384])
    p.add_argument("--steps", type=int, default=100, help="env steps per timed scan")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--tiny", action="store_true", help="CPU smoke: batch 4, 2 steps, 1 repeat")
    args = p.parse_args(argv)
    if args.tiny:
        args.batches, args.steps, args.repeats = [4], 2, 1
    rows = []
    for name in args.envs:
        peer = next((v for k, v in BRAX_PEER.items() if name.startswith(k)), None)
        for batch in args.batches:
            row = bench_env(name, batch, args.steps, args.repeats)
            if peer is not None:
                row.update(bench_brax(peer, batch, args.steps, args.repeats) or {})
            print(json.dumps(row), flush=True)
            rows.append(row)
            _write(args.out, rows)  # after every row: a timed-out GPU job keeps what it measured
    print(markdown(rows))


def _write(path: str | None, rows: list[dict]) -> None:
    if path:
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as f:
            json.dump({"meta": meta(), "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
