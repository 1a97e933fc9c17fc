"""Throughput of the MJX tasks beside the raw ``mjx.step`` rate and brax's own MJX envs.

For every env name and batch size it times a jitted ``lax.scan`` of ``--steps`` vmapped env
steps (random actions in [-1, 1], no resets) and reports env steps/s, beside:

* ``raw``: ``--steps * frame_skip`` vmapped ``mjx.step`` calls on the *same* ``mjx.Model``
  (same solver options), from the same reset states under random controls (held for
  ``frame_skip`` substeps), i.e. the physics limit for that model and card, divided by
  ``frame_skip`` to give env steps/s; ``ratio`` = ours / raw (goal: >= 0.8 at 4096);
* ``brax_matched``: brax's own MJX ``ant`` / ``halfcheetah`` env at the same batch with OUR
  model's solver options copied onto brax's model (``MATCHED_OPTS``: solver, iterations,
  line-search steps, integrator, cone, tolerance) -- "the same solver settings";
  brax's robot differs from gymnasium's (its ant collides only 4 foot spheres with the floor,
  gymnasium's every capsule), so at ``--brax-raw-batches`` brax's raw ``mjx.step`` rate is
  recorded too and ``brax_matched_ratio_to_raw`` is brax's task overhead beside ours;
* ``brax_own``: the same brax env with brax's own solver settings (at ``--brax-own-batches``);
* ``brax_samerobot``: brax's env code (its step, reward, observation, termination) stepping
  OUR model -- gymnasium's robot with our solver options, loaded with ``brax.io.mjcf`` -- at
  ``--brax-samerobot-batches``: brax's env of the same robot at the same batch and solver
  settings, so the physics are identical and only the task code differs (brax's
  ``ant`` without ``use_contact_forces`` skips the ``cfrc_ext`` pass our contact cost needs).
  brax is optional (never a dependency of envs_jax).

Compile time (ahead of time: tracing + XLA compile; rows without ``reset_compile_run_s``
recorded the first call minus the best) is reported separately from the steady state (best of
``--repeats`` after a warm-up run). With ``--gpu-lock FILE`` several benchmark processes can
share one GPU (:mod:`benchmarks.gpu_lock`: compiles in parallel, timed runs alone; its first
version locked only the runs, and a control row then ran below its single-process rate, cause
not isolated: see ``benchmarks/RESULTS.md``). Progress (build, reset, step and raw phases) goes
to stderr; a row's own columns are written before its raw baseline is timed.

Run on the GPU as ``python -m benchmarks.mjx_envs --out benchmarks/results/mjx_envs.json``;
``--tiny`` is a CPU smoke run. The JSON is rewritten after every row, so a job killed by a
time limit keeps the rows it finished; ``fetch-reach`` comes last because its MJX programs
(16 convex mesh geoms in contact with floor and table) take minutes to compile (5.6
CPU-minutes for reset + step on the 2-core CPU before the kinematics-only refresh).
Set ``JAX_DEFAULT_MATMUL_PRECISION`` as recorded in the JSON's ``precision`` field.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp

from benchmarks import common, gpu_lock

DEFAULT_ENVS = (
    "halfcheetah-safe",
    "halfcheetah-safe-fast",
    "ant-safe",
    "ant-safe-fast",
    "fetch-reach",
    "fetch-reach-fingers",
)
BRAX_PEER = {"halfcheetah": "halfcheetah", "ant": "ant"}


def _time(fn, *args, repeats: int) -> tuple[float, float]:
    """(compile seconds, best steady-state seconds) of ``fn(*args)``
    (:func:`benchmarks.common.time_compiled`: ahead-of-time compile, one warm-up call)."""
    t = common.time_compiled(fn, args, repeats=repeats)
    return t["compile_s"], t["call_s_min"]


def _reset(reset, *args):
    """Compile ``reset`` and run it: (states, compile + first-call seconds)."""
    t = common.time_compiled(reset, args, repeats=1)
    return t["out"], t["compile_s"] + t["first_call_s"]


def _say(text: str) -> None:
    """Progress line on stderr (GPU logs show where a row's time went when its process is
    killed before the row is printed)."""
    print(f"# {text}", file=sys.stderr, flush=True)


def bench_env(name: str, batch: int, steps: int, repeats: int, partial=None) -> dict:
    """Our env: vmapped reset once, then a scan of ``steps`` vmapped steps.

    ``partial(row)``, if given, receives our columns before the raw baseline is timed (a
    job killed during the raw compile keeps them)."""
    import envs_jax

    t0 = time.perf_counter()
    env, params = envs_jax.make(name)
    inner = env.unwrapped
    _say(f"{name} build: {time.perf_counter() - t0:.1f} s")
    keys = jax.random.split(jax.random.key(0), batch)
    states, reset_s = _reset(jax.vmap(inner.reset, in_axes=(0, None)), keys, params)
    _say(f"{name} {batch} reset compile+run: {reset_s:.1f} s")

    @jax.jit
    def run(states, key):
        def body(st, k):
            ka, ks = jax.random.split(k)
            a = jax.random.uniform(ka, (batch, inner.action_size), jnp.float32, -1.0, 1.0)
            ks = jax.random.split(ks, batch)
            st = jax.vmap(inner.step, in_axes=(0, 0, 0, None))(ks, st, a, params)
            return st, st.reward.sum()

        return jax.lax.scan(body, states, jax.random.split(key, steps))

    compile_s, best = _time(run, states, jax.random.key(1), repeats=repeats)
    out = {
        "env": name,
        "solver": common.solver_record(inner),
        "batch": batch,
        "steps": steps,
        "compile_s": compile_s,
        "reset_compile_run_s": reset_s,
        "env_steps_per_s": batch * steps / best,
    }
    _say(f"{name} {batch} step: compile {compile_s:.1f} s")
    if partial is not None:
        partial(out)
    t0 = time.perf_counter()
    out.update(bench_raw(inner.sim, mjx_data(states.sim), batch, steps, repeats))
    _say(f"{name} {batch} raw: {time.perf_counter() - t0:.1f} s")
    out["ratio_to_raw"] = out["env_steps_per_s"] / out["raw_env_steps_per_s"]
    return out


def mjx_data(sim_state):
    """The ``mjx.Data`` inside a task's simulator state (fetch-reach pairs it with the goal)."""
    return getattr(sim_state, "data", sim_state)


def bench_raw(task, data, batch: int, steps: int, repeats: int) -> dict:
    """Raw ``mjx.step`` rate of our model from our reset states (:func:`raw_step_time`)."""
    lo, hi = task.ctrl_low, task.ctrl_high
    compile_s, best = raw_step_time(task.model, data, lo, hi, task.frame_skip, steps, repeats)
    return {
        "raw_compile_s": compile_s,
        "raw_env_steps_per_s": batch * steps / best,
        "frame_skip": task.frame_skip,
        "raw_baseline": RAW_BASELINE + ("+mocap" if data.mocap_pos.shape[1] else ""),
    }


#: Largest per-axis mocap displacement per env step in the raw baseline (m; fetch-reach's
#: control law moves its mocap to ``gripper + 0.05 a`` with ``a`` in [-1, 1]).
MOCAP_STEP = 0.05

#: How the raw rates are taken (recorded in every row; see :func:`raw_step_time`).
RAW_BASELINE = "reset_states_random_ctrl"


def raw_step_time(model, data, ctrl_low, ctrl_high, frame_skip: int, steps: int, repeats: int):
    """Time ``steps * frame_skip`` vmapped ``mjx.step`` calls: ``(compile, best)`` seconds.

    Starts from ``data`` (the ``[batch]`` ``mjx.Data`` of the env's own reset states) and
    draws a uniform random control in ``[ctrl_low, ctrl_high]`` per env step, held for
    ``frame_skip`` substeps, so the physics sees the same kind of states and controls as
    the env it is the limit of. Mocap bodies (fetch-reach's gripper target) move by a
    uniform random step of at most ``MOCAP_STEP`` per axis and env step, as the task's
    control law moves them (``gripper + 0.05 a``). (Rows without a ``raw_baseline`` field
    stepped the raw runs from the reset pose with zero control -- ours from ``qpos0`` at rest:
    fine for a 1-iteration solver, but with the CPU-MuJoCo solver's tolerance exit the
    vmapped solver loop, which runs until its slowest env converges, then did fewer
    iterations than under the task's random actions.)
    """
    from mujoco import mjx

    lo, hi = jnp.asarray(ctrl_low, jnp.float32), jnp.asarray(ctrl_high, jnp.float32)
    batch = jax.tree.leaves(data)[0].shape[0]

    @jax.jit
    def run(d, key):
        def substep(d, _):
            return jax.vmap(mjx.step, in_axes=(None, 0))(model, d), None

        def body(d, k):
            kc, km = jax.random.split(k)
            d = d.replace(ctrl=jax.random.uniform(kc, (batch, lo.shape[0]), jnp.float32, lo, hi))
            if d.mocap_pos.shape[1]:
                u = jax.random.uniform(km, d.mocap_pos.shape, jnp.float32, -1.0, 1.0)
                d = d.replace(mocap_pos=d.mocap_pos + MOCAP_STEP * u)
            return jax.lax.scan(substep, d, None, length=frame_skip)[0], None

        return jax.lax.scan(body, d, jax.random.split(key, steps))[0].qpos.sum()

    return _time(run, data, jax.random.key(2), repeats=repeats)


#: Solver options copied from our model onto brax's for the same-solver comparison.
MATCHED_OPTS = ("solver", "iterations", "ls_iterations", "integrator", "cone", "tolerance")


def matched_sys(brax_sys, our_model):
    """brax's ``System`` with our model's solver options (robot, contacts, dt stay brax's)."""
    cur = brax_sys.opt
    new = {}
    for k in MATCHED_OPTS:
        v = getattr(our_model.opt, k)
        old = getattr(cur, k)
        new[f"opt.{k}"] = v if hasattr(old, "shape") else type(old)(int(v))
    return brax_sys.tree_replace(new)


def _opt_name(v) -> str:
    return getattr(v, "name", None) or str(v)


def bench_brax(
    peer: str,
    batch: int,
    steps: int,
    repeats: int,
    our_model=None,
    raw: bool = False,
    our_mj_model=None,
) -> dict | None:
    """brax's own MJX env (optional); None if brax is not importable.

    With ``our_model`` brax's model takes our solver options (``MATCHED_OPTS``; keys
    ``brax_matched_*``); with ``our_mj_model`` brax's env steps our whole model (gymnasium's
    robot and our solver; keys ``brax_samerobot_*``); else brax's own settings
    (``brax_own_*``). ``raw`` adds the raw ``mjx.step`` rate of brax's model, so brax's task
    overhead can be read beside ours.
    """
    try:
        from brax import envs as brax_envs
        from brax.io import mjcf
    except Exception:  # noqa: BLE001 - any import failure means "no peer"
        return None
    env = brax_envs.get_environment(peer, backend="mjx")
    tag = "brax_own"
    if our_mj_model is not None:
        env.sys = mjcf.load_model(our_mj_model)
        tag = "brax_samerobot"
    elif our_model is not None:
        env.sys = matched_sys(env.sys, our_model)
        tag = "brax_matched"
    keys = jax.random.split(jax.random.key(0), batch)
    states, _ = _reset(jax.vmap(env.reset), keys)

    @jax.jit
    def run(states, key):
        def body(st, k):
            a = jax.random.uniform(k, (batch, env.action_size), jnp.float32, -1.0, 1.0)
            st = jax.vmap(env.step)(st, a)
            return st, st.reward.sum()

        return jax.lax.scan(body, states, jax.random.split(key, steps))

    compile_s, best = _time(run, states, jax.random.key(1), repeats=repeats)
    out = {
        f"{tag}_env": peer,
        f"{tag}_solver": {k: _opt_name(getattr(env.sys.opt, k)) for k in MATCHED_OPTS},
        f"{tag}_compile_s": compile_s,
        f"{tag}_env_steps_per_s": batch * steps / best,
    }
    if raw:
        out.update(_brax_raw(env, states, batch, steps, repeats, tag))
        raw_rate = out[f"{tag}_raw_env_steps_per_s"]
        out[f"{tag}_ratio_to_raw"] = out[f"{tag}_env_steps_per_s"] / raw_rate
    return out


def _brax_raw(env, states, batch: int, steps: int, repeats: int, tag: str) -> dict:
    """Raw ``mjx.step`` rate of brax's (possibly re-solvered) model from its reset states."""
    frame_skip = int(env._n_frames)  # noqa: SLF001 - brax keeps frame_skip private
    lo, hi = env.sys.mj_model.actuator_ctrlrange.T
    data = states.pipeline_state
    _, best = raw_step_time(env.sys, data, lo, hi, frame_skip, steps, repeats)
    return {
        f"{tag}_raw_env_steps_per_s": batch * steps / best,
        f"{tag}_frame_skip": frame_skip,
    }


def envs_jax_task(name: str):
    """The ``MjxTask`` of one of our envs: ``.model`` (its solver options are copied onto
    brax's) and ``.mj_model`` (stepped by brax's env code for the same-robot peer)."""
    import envs_jax

    return envs_jax.make(name)[0].unwrapped.sim


def meta() -> dict:
    import mujoco

    return {
        "device": str(jax.devices()[0].device_kind),
        "backend": jax.default_backend(),
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "mujoco_mjx": common.package_version("mujoco-mjx"),
        "brax": common.package_version("brax"),
        "python": platform.python_version(),
        "precision": os.environ.get("JAX_DEFAULT_MATMUL_PRECISION", "default"),
    }


def _g(r: dict, key: str, fmt: str = ".3g") -> str:
    v = r.get(key)
    return "-" if v is None else format(v, fmt)


def markdown(rows: list[dict]) -> str:
    lines = [
        "| env | batch | env steps/s | raw mjx.step / frame_skip | ratio | compile s "
        "| brax, our solver | brax raw | brax ratio | brax, own solver "
        "| brax code, our model | ours / that |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['env']} | {r['batch']} | {_g(r, 'env_steps_per_s')} | "
            f"{_g(r, 'raw_env_steps_per_s')} | {_g(r, 'ratio_to_raw', '.2f')} | "
            f"{_g(r, 'compile_s', '.1f')} | {_g(r, 'brax_matched_env_steps_per_s')} | "
            f"{_g(r, 'brax_matched_raw_env_steps_per_s')} | "
            f"{_g(r, 'brax_matched_ratio_to_raw', '.2f')} | {_g(r, 'brax_own_env_steps_per_s')} | "
            f"{_g(r, 'brax_samerobot_env_steps_per_s')} | "
            f"{_g(r, 'ours_vs_brax_samerobot', '.2f')} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=None, help="JSON output path")
    p.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS))
    p.add_argument("--batches", nargs="+", type=int, default=[1024, 4096, 16384])
    p.add_argument("--steps", type=int, default=100, help="env steps per timed scan")
    p.add_argument("--repeats", type=int, default=3)
    for peer, default, what in (
        ("raw", [4096], "brax's model also gets its raw mjx.step rate"),
        ("own", [4096], "brax's env also runs with brax's own solver settings"),
        ("matched", None, "brax's robot runs with our solver (default: every batch)"),
        ("samerobot", [4096], "brax's env code steps our model (same robot, same solver)"),
    ):
        p.add_argument(
            f"--brax-{peer}-batches",
            nargs="*",
            type=int,
            default=default,
            help=f"batches at which {what}",
        )
    p.add_argument("--tiny", action="store_true", help="CPU smoke: batch 4, 2 steps, 1 repeat")
    p.add_argument(
        "--gpu-lock",
        default=None,
        help="lock file for several benchmark processes on one GPU: compiles share it, "
        "device runs hold it alone",
    )
    args = p.parse_args(argv)
    gpu_lock.PATH = args.gpu_lock
    if args.tiny:
        args.batches, args.steps, args.repeats = [4], 2, 1
        args.brax_raw_batches = args.brax_own_batches = args.brax_samerobot_batches = [4]
    if args.brax_matched_batches is None:
        args.brax_matched_batches = args.batches
    rows = []
    for name in args.envs:
        peer = next((v for k, v in BRAX_PEER.items() if name.startswith(k)), None)
        for batch in args.batches:
            row = bench_env(
                name,
                batch,
                args.steps,
                args.repeats,
                partial=lambda r: _write(args.out, [*rows, r]),
            )
            if peer is not None:
                row.update(brax_peers(peer, envs_jax_task(name), row, args))
            print(json.dumps(row), flush=True)
            rows.append(row)
            _write(args.out, rows)  # after every row: a timed-out GPU job keeps what it measured
    print(markdown(rows))


def brax_peers(peer: str, task, row: dict, args) -> dict:
    """The brax columns of our ``row``, for the peers asked for at its batch."""
    out: dict = {}
    batch = row["batch"]
    bench = (peer, batch, args.steps, args.repeats)
    if batch in args.brax_matched_batches:
        raw = batch in args.brax_raw_batches
        out.update(bench_brax(*bench, our_model=task.model, raw=raw) or {})
    if batch in args.brax_samerobot_batches:
        out.update(bench_brax(*bench, our_mj_model=task.mj_model) or {})
        same = out.get("brax_samerobot_env_steps_per_s")
        if same:  # the same model: our raw rate is its raw rate
            out["brax_samerobot_ratio_to_raw"] = same / row["raw_env_steps_per_s"]
            out["ours_vs_brax_samerobot"] = row["env_steps_per_s"] / same
    if batch in args.brax_own_batches:
        out.update(bench_brax(*bench) or {})
    return out


def _write(path: str | None, rows: list[dict]) -> None:
    if path:
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as f:
            json.dump({"meta": meta(), "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
