"""The certificate of trained policies: sampled decrease condition, margins, bound, search.

:func:`certify_policy` works on any env / policy / :class:`LyapunovSpec` (tests use a
linear system with a known quadratic L); :func:`certify_run` loads a run directory with
:func:`lyajax.evaluation.loading.load_run` and certifies every seed. One compiled program
rolls out seeds x episodes (:func:`lyajax.certify.samples.collect`); a second one runs the
adversarial search and the 2-D residual map (:mod:`lyajax.certify.search`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from lyajax.certify import samples, search, stats
from lyajax.certify.spec import LyapunovSpec, check_supported, lyapunov_spec


def default_slice(env: Any) -> tuple[int, int]:
    """The env's ``map_dims`` where it has them (CartPole: θ, θ̇; CartPole-Safe: x, ẋ, the
    constrained coordinate), else the first two observation dims."""
    dims = getattr(env, "map_dims", None)
    return tuple(dims) if dims is not None else (0, 1)


class Subject(NamedTuple):
    """What is certified: the env, its params, the policy's ``act`` and the Lyapunov spec."""

    env: Any
    params: Any
    act: Any
    spec: LyapunovSpec


class SearchOptions(NamedTuple):
    """Sizes of the adversarial search and of the 2-D residual map (:mod:`.search`)."""

    starts: int  # start points per seed (half the worst visited states, half uniform)
    steps: int  # gradient-ascent steps
    step_size: float
    noise_keys: int  # env-noise keys of the searched expectation
    verify_keys: int  # fresh keys the found states are verified with
    dims: tuple[int, int]  # the two obs dims of the map
    grid: int  # points per side of the map


def _search_program(subject: Subject, opts: SearchOptions):
    """Pure ``(agent_states [S], templates [S], boxes, centres, starts, keys) -> results``."""
    env, params, act, spec = subject

    def one_seed(st, template, lo, hi, center, starts, k_search, k_verify):
        keys = jax.random.split(k_search, opts.noise_keys)
        vkeys = jax.random.split(k_verify, opts.verify_keys)
        fn = lambda s: search.expected_residual(env, params, act, spec, st, template, s, keys)[0]
        best_s, best_v = search.ascend(fn, starts, lo, hi, opts.steps, opts.step_size)
        verify = lambda s: search.expected_residual(env, params, act, spec, st, template, s, vkeys)
        v_res, v_cost = jax.vmap(verify)(best_s)
        xs, ys, grid = search.slice_grid(center, opts.dims, lo, hi, opts.grid)
        g_res, _ = jax.vmap(jax.vmap(verify))(grid)
        return best_s, best_v, v_res, v_cost, xs, ys, g_res

    return jax.vmap(one_seed)


def certify_policy(
    env: Any,
    params: Any,
    act: Any,
    agent_states: Any,
    seeds: Sequence[int],
    spec: LyapunovSpec,
    *,
    episodes: int = 1000,
    eval_seed: int = 0,
    deterministic: bool = True,
    eta: float = 0.0,
    adversarial: bool = True,
    starts: int = 64,
    search_steps: int = 100,
    step_size: float = 0.02,
    noise_keys: int = 8,
    verify_keys: int = 64,
    slice_dims: tuple[int, int] | None = None,
    grid: int = 41,
    env_name: str = "env",
) -> tuple[dict, dict]:
    """Certify ``agent_states [S]`` (module docstring; statistics in :mod:`lyajax.certify.stats`).

    Returns:
        ``(record, arrays)``: the JSON-able record (per seed and timings) and numpy arrays
        for the plot (``lyapunov [S, E, T]``, ``alive``, ``obs``, ``residual``, and with the
        search ``slice_x``, ``slice_y``, ``slice_residual [S, n, n]``, ``found [S, M, obs]``,
        ``found_residual [S, M]``).

    Raises:
        ValueError: bad option values, NaN in the critic, an env that cannot be searched.
    """
    dims = _check_options(
        env, params, env_name, episodes, eta, adversarial, (starts, search_steps, grid), slice_dims
    )
    subject = Subject(env, params, act, spec)
    base = jax.random.key(eval_seed)
    seed_keys = jax.vmap(lambda s: jax.random.fold_in(base, s))(np.asarray(seeds, np.uint32))
    steps, res, timing = _rollouts(subject, agent_states, seed_keys, episodes, deterministic)
    per_seed = _seed_rows(spec, agent_states, seeds, steps, res, eta)
    arrays = {
        "lyapunov": res["lyapunov"],
        "alive": steps.alive,
        "obs": steps.obs,
        "residual": res["residual"],
        "signal": steps.signal,
    }
    if adversarial:
        opts = SearchOptions(starts, search_steps, step_size, noise_keys, verify_keys, dims, grid)
        t0 = time.perf_counter()
        found = _adversarial(subject, opts, agent_states, steps, res, seed_keys)
        timing["search_s"] = time.perf_counter() - t0
        arrays |= found.pop("arrays")
        for i, row in enumerate(per_seed):
            row["adversarial"] = _search_row(found, i, spec.mode, eta)
        timing["slice_dims"] = list(dims)
    record = {
        "algo": spec.algo,
        "mode": spec.mode,
        "signal": spec.signal,
        "episodes": episodes,
        "horizon": int(env.max_steps),
        "deterministic": deterministic,
        "eta": eta,
        "eval_seed": eval_seed,
        "timing": timing,
        "seeds": per_seed,
    }
    return record, arrays


def _rollouts(subject: Subject, agent_states, seed_keys, episodes: int, deterministic: bool):
    """``(steps, residuals, timing)`` of ``episodes`` rollouts per seed, one compiled program."""
    env, params, act, spec = subject
    horizon = int(env.max_steps)
    ep_keys = jax.vmap(lambda k: jax.random.split(k, episodes))(seed_keys)

    def rollouts(states, keys):
        return samples.collect(env, params, act, spec, states, keys, horizon, deterministic)

    t0 = time.perf_counter()
    steps, res = jax.block_until_ready(jax.jit(rollouts)(agent_states, ep_keys))
    t1 = time.perf_counter()
    steps, res = jax.tree.map(np.asarray, steps), jax.tree.map(np.asarray, res)
    return steps, res, {"rollout_s": t1 - t0, "transitions": int(steps.alive.sum())}


def _check_options(env, params, env_name, episodes, eta, adversarial, sizes, slice_dims):
    """Option checks before anything is compiled; returns the slice dims."""
    if episodes < 1:
        raise ValueError(f"--episodes {episodes}: must be >= 1")
    if not (np.isfinite(eta) and eta >= 0):
        raise ValueError(f"eta = {eta}: must be a finite number >= 0")
    if not adversarial:
        return None
    for name, v in zip(("starts", "search_steps", "grid"), sizes, strict=True):
        if v < 1:
            raise ValueError(f"{name} = {v}: must be >= 1")
    dims = tuple(slice_dims or default_slice(env))
    if not all(0 <= d < env.obs_size for d in dims) or dims[0] == dims[1]:
        raise ValueError(f"--slice {dims}: two different dims in [0, {env.obs_size})")
    shape = jax.eval_shape(lambda k: env.reset(k, params), jax.random.key(0))
    search.check_searchable(env_name, shape)  # refused before the rollouts
    return dims


def _seed_rows(spec, agent_states, seeds, steps, res, eta) -> list[dict]:
    """:func:`lyajax.certify.stats.seed_statistics` of every seed, with its alpha3, gamma."""
    alpha3 = np.asarray(jax.vmap(spec.alpha3)(agent_states), np.float64)
    gamma = np.asarray(jax.vmap(spec.gamma)(agent_states), np.float64)
    rows = []
    for i, seed in enumerate(seeds):
        row = stats.seed_statistics(
            spec.mode,
            res["lyapunov"][i],
            res["lyapunov_next"][i],
            steps.signal[i],
            res["residual"][i],
            steps.alive[i],
            alpha3=float(alpha3[i]),
            gamma=float(gamma[i]),
            eta=eta,
        )
        if spec.horizon > 0:  # an N-step-sum critic: beside its exact target
            row["horizon_sum"] = stats.horizon_sum_check(
                res["lyapunov"][i], steps.signal[i], steps.alive[i], spec.horizon, float(alpha3[i])
            )
        rows.append({"seed": int(seed), "alpha3": float(alpha3[i]), "gamma": float(gamma[i])} | row)
    return rows


def _adversarial(subject: Subject, opts: SearchOptions, agent_states, steps, res, seed_keys):
    """Boxes of visited states, start points (worst visited + uniform), search and map."""
    env, params = subject.env, subject.params
    template = jax.vmap(lambda k: samples.EP.episode_start(env, params, k)[0])(seed_keys)
    alive = steps.alive
    obs = steps.obs
    lo = np.stack([o[a].min(0) for o, a in zip(obs, alive, strict=True)])
    hi = np.stack([o[a].max(0) for o, a in zip(obs, alive, strict=True)])
    center = np.stack([np.median(o[a], 0) for o, a in zip(obs, alive, strict=True)])
    start = _start_points(obs, alive, res["residual"], lo, hi, opts.starts)
    k_search = jax.vmap(lambda k: jax.random.fold_in(k, 1))(seed_keys)
    k_verify = jax.vmap(lambda k: jax.random.fold_in(k, 2))(seed_keys)
    program = _search_program(subject, opts)
    out = jax.jit(program)(
        agent_states,
        template,
        jnp.asarray(lo),
        jnp.asarray(hi),
        jnp.asarray(center),
        jnp.asarray(start),
        k_search,
        k_verify,
    )
    best_s, best_v, v_res, v_cost, xs, ys, g_res = (np.asarray(x) for x in out)
    return {
        "best_v": best_v,
        "v_res": v_res,
        "v_cost": v_cost,
        "best_s": best_s,
        "lo": lo,
        "hi": hi,
        "arrays": {
            "found": best_s,
            "found_residual": v_res,
            "slice_x": xs,
            "slice_y": ys,
            "slice_residual": g_res,
            "slice_center": center,
        },
    }


def _start_points(obs, alive, residual, lo, hi, starts: int) -> np.ndarray:
    """``[S, starts, obs]``: per seed the ``starts // 2`` visited states of the largest
    residual, the rest uniform in the seed's box ``[lo, hi]``."""
    n_worst = starts // 2
    rng = np.random.default_rng(0)
    start = []
    for i in range(obs.shape[0]):
        r = np.where(alive[i], residual[i], -np.inf).reshape(-1)
        worst = obs[i].reshape(-1, obs.shape[-1])[np.argsort(r)[::-1][:n_worst]]
        uniform = rng.uniform(lo[i], hi[i], (starts - len(worst), obs.shape[-1]))
        start.append(np.concatenate([worst, uniform]).astype(np.float32))
    return np.stack(start)


def _search_row(found: dict, i: int, mode: str, eta: float) -> dict:
    v_res, v_cost = found["v_res"][i], found["v_cost"][i]
    counted = v_res > 0 if mode == "mss" else (v_res > 0) & (v_cost > eta)
    worst = int(np.argmax(np.where(np.isfinite(v_res), v_res, -np.inf)))
    return {
        "starts": int(len(v_res)),
        "box_low": found["lo"][i].tolist(),
        "box_high": found["hi"][i].tolist(),
        "max_residual_search_keys": float(np.max(found["best_v"][i])),
        "max_residual_fresh_keys": float(v_res[worst]),
        "worst_state": found["best_s"][i][worst].tolist(),
        "violations_found": int(counted.sum()),
    }


def certify_run(
    run_dir: str | Path,
    *,
    checkpoint: bool = False,
    seeds: Sequence[int] | None = None,
    **options: Any,
) -> tuple[dict, dict]:
    """:func:`certify_policy` on every (selected) seed of a run directory.

    Raises:
        lyajax.runs.RunDirError: missing or unreadable run directory.
        ValueError: an algorithm without a Lyapunov critic (checked before loading), bad
            options, NaN in the critic.
    """
    from lyajax import builder
    from lyajax.evaluation.loading import load_run, read_record

    record = read_record(Path(run_dir))
    check_supported(record["algo"])  # before the (slow) load
    loaded = load_run(run_dir, checkpoint=checkpoint, seeds=seeds)
    built = builder.build(record["algo"], record["env"], record["sets"], record["steps"])
    spec = lyapunov_spec(record["algo"], built.configs["agent"])
    out, arrays = certify_policy(
        loaded.env,
        loaded.env_params,
        loaded.agent.act,
        loaded.states,
        loaded.seeds,
        spec,
        env_name=loaded.env_name,
        **options,
    )
    out = {"run_dir": str(run_dir), "env": loaded.env_name, "policy": loaded.source} | out
    return out, arrays
