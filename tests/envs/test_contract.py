"""The env contract (DESIGN.md §4, §6.3), checked for EVERY name in ``envs_jax.names()``.

Shapes, dtypes, finiteness, identical tree structure / dtypes / weak types of reset vs step,
non-negative costs, jit and vmap over 1024 envs, same key -> same trajectory, truncation at
exactly ``max_steps`` (through ``envs_jax.make``), no recompilation when a step is fed its own
output, the NaN-action policy and bad action shapes.

MJX envs: the checks that need no XLA compile (static attributes, reset-vs-step signatures via
``jax.eval_shape``, bad action shapes) run for every name. The compiled checks (three
programs per env) run, marked ``slow``, for one MJX env (``MJX_IN_CI``); for the
other MJX names they are skipped unless ``LYAJAX_MJX_CONTRACT=1``, because one MJX reset +
step compile measured 40 s + 46 s wall (24 s CPU) on the 2-core CI-class machine, and seven
MJX names would exceed the suite's time budget.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from env_params import env_params

import envs_jax
from envs_jax.base import Box, Discrete

NUM_ENVS = 1024
TRUNCATE_AT = 4  # max_steps override used for the truncation check


def sample_action(env, key):
    space = env.action_space
    if isinstance(space, Discrete):
        return jax.random.randint(key, (), 0, space.n)
    return jax.random.uniform(key, (env.action_size,), jnp.float32, -1.0, 1.0)


class Harness:
    """One env made with ``max_steps=TRUNCATE_AT`` and its jitted functions (built once)."""

    def __init__(self, name):
        self.name = name
        self.default_env, _ = envs_jax.make(name)
        self.env, self.params = envs_jax.make(name, max_steps=TRUNCATE_AT)
        self.traces = 0

        def counted_step(key, state, action, params):
            self.traces += 1  # runs only while tracing
            return self.env.step(key, state, action, params)

        self.reset = jax.jit(self.env.reset)
        self.step = jax.jit(counted_step)

        def reset_act_step(key, params):  # one program: vmapped reset, action draw, step
            keys = jax.random.split(key, NUM_ENVS)
            states = jax.vmap(self.env.reset, in_axes=(0, None))(keys, params)
            akeys = jax.random.split(jax.random.fold_in(key, 1), NUM_ENVS)
            actions = jax.vmap(lambda k: sample_action(self.env, k))(akeys)
            nxt = jax.vmap(self.env.step, in_axes=(0, 0, 0, None))(keys, states, actions, params)
            return keys, actions, nxt

        self.batched = jax.jit(reset_act_step)
        self._reset_shapes = None

    def reset_shapes(self):
        """``jax.eval_shape`` of reset, traced once per harness and shared by the tests that
        only trace (an MJX reset trace takes up to 15 s: fetch-reach's 32 collision pairs)."""
        if self._reset_shapes is None:
            self._reset_shapes = jax.eval_shape(self.env.reset, jax.random.key(1), self.params)
        return self._reset_shapes

    def rollout(self, key, num_steps):
        """Python loop of jitted steps with random actions; stops at the episode end."""
        k_reset, key = jax.random.split(key)
        states = [self.reset(k_reset, self.params)]
        for k in jax.random.split(key, num_steps):
            k_act, k_step = jax.random.split(k)
            nxt = self.step(k_step, states[-1], sample_action(self.env, k_act), self.params)
            states.append(nxt)
            if bool(nxt.terminated | nxt.truncated):
                break
        return states


_HARNESSES: dict[str, Harness] = {}


def harness(name):
    if name not in _HARNESSES:
        _HARNESSES[name] = Harness(name)
    return _HARNESSES[name]


def same_worker(param):
    """``param`` (an env name or its ``pytest.param``) in the xdist group of its env name: one
    worker (``--dist loadgroup``) builds the env's harness and compiles or traces its
    programs once for all the tests of that env."""
    if not isinstance(param, type(pytest.param(None))):
        param = pytest.param(param)
    (name,) = param.values
    group = pytest.mark.xdist_group(f"contract_{name}")
    return pytest.param(name, marks=[*param.marks, group], id=param.id)


@pytest.fixture(scope="module", params=[same_worker(p) for p in env_params()])
def h(request):
    """A harness whose tests compile programs."""
    return harness(request.param)


@pytest.fixture(scope="module", params=[same_worker(n) for n in envs_jax.names()])
def h_traced(request):
    """A harness whose tests only trace (``jax.eval_shape``): cheap for every env."""
    return harness(request.param)


def signature(shapes):
    """Tree structure and (shape, dtype, weak_type) of every leaf of an ``eval_shape`` output."""
    leaves = [
        (x.shape, x.dtype, bool(getattr(x, "weak_type", False))) for x in jax.tree.leaves(shapes)
    ]
    return jax.tree.structure(shapes), leaves


def test_static_attributes(h_traced):
    h = h_traced
    env = h.default_env
    assert isinstance(env.name, str) and env.name == h.name
    assert env.obs_size > 0 and env.action_size > 0 and env.max_steps > 0
    assert isinstance(env.observation_space, Box)
    assert tuple(env.observation_space.shape) == (env.obs_size,)
    assert isinstance(env.action_space, (Box, Discrete))
    if isinstance(env.action_space, Box):  # policies always act in [-1, 1]^n
        assert tuple(env.action_space.shape) == (env.action_size,)
        np.testing.assert_array_equal(np.broadcast_to(env.action_space.low, (env.action_size,)), -1)
        np.testing.assert_array_equal(np.broadcast_to(env.action_space.high, (env.action_size,)), 1)
    assert "disturbance" in h.params._fields
    for leaf in jax.tree.leaves(h.params):
        assert jnp.asarray(leaf).dtype == jnp.float32


def test_reset_and_step_shapes_dtypes_and_tree_match(h_traced):
    h = h_traced
    key = jax.random.key(1)
    state = h.reset_shapes()
    action = jax.eval_shape(lambda k: sample_action(h.env, k), key)
    nxt = jax.eval_shape(h.env.step, key, state, action, h.params)
    assert state.obs.shape == (h.env.obs_size,) and state.obs.dtype == jnp.float32
    for field in ("reward", "cost", "safety_cost"):
        assert getattr(nxt, field).shape == () and getattr(nxt, field).dtype == jnp.float32
    assert nxt.terminated.dtype == jnp.bool_ and nxt.truncated.dtype == jnp.bool_
    assert nxt.t.dtype == jnp.int32 and nxt.t.shape == ()
    assert {"violation", "nan_action"} <= set(state.info)
    for v in nxt.info.values():
        assert v.shape == () and v.dtype == jnp.float32
    # identical structure, shapes, dtypes and weak types: feeding step its own output is safe
    assert signature(state) == signature(nxt)


def test_reset_obs_inside_observation_space(h):
    state = h.reset(jax.random.key(1), h.params)
    assert int(state.t) == 0
    space = h.env.observation_space
    obs = np.asarray(state.obs)
    assert np.all(obs >= np.asarray(space.low)) and np.all(obs <= np.asarray(space.high))


def test_finite_rollout_and_nonnegative_costs(h):
    for seed in range(3):
        for st in h.rollout(jax.random.key(seed), 12):
            for leaf in (st.obs, st.reward, st.cost, st.safety_cost, *st.info.values()):
                assert np.all(np.isfinite(np.asarray(leaf))), h.name
            assert float(st.cost) >= 0.0 and float(st.safety_cost) >= 0.0


def test_same_key_same_trajectory(h):
    a = h.rollout(jax.random.key(7), 6)
    b = h.rollout(jax.random.key(7), 6)
    assert len(a) == len(b)
    for sa, sb in zip(a, b):
        for la, lb in zip(jax.tree.leaves(sa), jax.tree.leaves(sb)):
            np.testing.assert_array_equal(np.asarray(la), np.asarray(lb))


def test_no_recompilation_on_second_call(h):
    key = jax.random.key(3)
    state = h.reset(key, h.params)
    action = sample_action(h.env, key)
    state = h.step(key, state, action, h.params)
    before = h.traces
    for k in jax.random.split(key, 3):
        state = h.step(k, state, sample_action(h.env, k), h.params)
    assert h.traces == before


def test_truncation_exactly_at_max_steps(h):
    assert h.env.max_steps == TRUNCATE_AT
    assert h.default_env.max_steps == h.default_env.unwrapped.max_steps
    for seed in range(4):
        key = jax.random.key(seed)
        st = h.reset(key, h.params)
        zero = jnp.zeros((), jnp.int32) if isinstance(h.env.action_space, Discrete) else None
        action = zero if zero is not None else jnp.zeros(h.env.action_size, jnp.float32)
        for _ in range(TRUNCATE_AT):
            st = h.step(key, st, action, h.params)
            want = int(st.t) >= TRUNCATE_AT and not bool(st.terminated)
            assert bool(st.truncated) == want
            if bool(st.terminated):
                break
        if not bool(st.terminated):
            assert int(st.t) == TRUNCATE_AT and bool(st.truncated)
            return
    pytest.fail(f"{h.name}: every zero-action episode terminated before {TRUNCATE_AT} steps")


#: Per attempt, and attempts, of the MJX vmap check in a subprocess (see below).
VMAP_SUBPROCESS_TIMEOUT_S, VMAP_SUBPROCESS_ATTEMPTS = 300, 3


def test_jit_vmap_over_1024_envs_matches_single(h):
    """MJX envs run the 1024-env program in a fresh process, retried on a timeout: on
    XLA:CPU (jaxlib 0.10.2, 2 cores) the batched LAPACK Cholesky of MJX's solver sometimes
    blocks forever (``lapack_spotrf_ffi`` -> ``ParallelBatchMap`` -> ``BlockingCounter::Wait``,
    seen with gdb in this test; README "Known problems"). ``envs_jax.xla_cpu`` now avoids
    that block with an XLA flag (regression test: ``test_xla_cpu.py``); this guard stays as a
    safety net. A hang is the library's, not an assertion failure, so it is retried; an
    assertion failure in the subprocess fails. The subprocess writes the batched rows it
    checked; the single-env reset + step they must equal run here, with this harness's
    jitted functions (the other contract tests compile them anyway; the single-env programs
    have no batched LAPACK), so the subprocess compiles only the batched program."""
    if not getattr(h.default_env.unwrapped, "costly_reset", False):
        compare_with_single(h, *batched_rows(h))
        return
    for _ in range(VMAP_SUBPROCESS_ATTEMPTS):
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "rows.npz"
            cmd = [sys.executable, __file__, h.name, str(path)]
            try:
                done = subprocess.run(cmd, capture_output=True, timeout=VMAP_SUBPROCESS_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                continue
            assert done.returncode == 0, done.stderr.decode()[-3000:]
            with np.load(path) as z:
                rows = [[z[f"row{i}_{j}"] for j in range(int(z["leaves"]))] for i in ROWS]
                compare_with_single(h, jax.random.wrap_key_data(z["keys"]), z["actions"], rows)
        return
    pytest.fail(f"{h.name}: the vmap check hung {VMAP_SUBPROCESS_ATTEMPTS} times")


#: The rows of the batched program compared with single-env calls: the first and the last.
ROWS = (0, NUM_ENVS - 1)


def batched_rows(h):
    """1024 vmapped reset + step in one program: shapes, finiteness, non-negative costs.

    Returns:
        ``(keys, actions, rows)``: the keys and actions of ``ROWS``, and for each of those
        rows the leaves of its batched next state (``jax.tree.leaves`` order).
    """
    keys, actions, nxt = h.batched(jax.random.key(11), h.params)
    assert nxt.obs.shape == (NUM_ENVS, h.env.obs_size)
    assert nxt.reward.shape == nxt.terminated.shape == (NUM_ENVS,)
    assert np.all(np.isfinite(np.asarray(nxt.obs)))
    assert np.all(np.asarray(nxt.cost) >= 0) and np.all(np.asarray(nxt.safety_cost) >= 0)
    idx = np.asarray(ROWS)
    # one host copy per leaf, indexed in numpy: indexing the device arrays would compile a
    # slicing program per distinct leaf shape (about 3 s for an MJX state's ~100 leaves)
    leaves = [np.asarray(x) for x in jax.tree.leaves(nxt)]
    rows = [[x[i] for x in leaves] for i in ROWS]
    return keys[idx], np.asarray(actions)[idx], rows


def compare_with_single(h, keys, actions, rows):
    """The batched rows equal the single-env jitted reset + step from the same key/action."""
    for k, row in enumerate(ROWS):
        single = h.step(keys[k], h.reset(keys[k], h.params), actions[k], h.params)
        leaves = jax.tree.leaves(single)
        assert len(leaves) == len(rows[k])
        for a, b in zip(leaves, rows[k]):
            np.testing.assert_allclose(
                np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5, err_msg=f"row {row}"
            )


def test_nan_action_terminates_with_flag(h):
    if isinstance(h.env.action_space, Discrete):
        pytest.skip("discrete actions cannot be NaN")
    key = jax.random.key(5)
    action = jnp.zeros(h.env.action_size, jnp.float32).at[0].set(jnp.nan)
    nxt = h.step(key, h.reset(key, h.params), action, h.params)
    assert bool(nxt.terminated) and float(nxt.info["nan_action"]) == 1.0
    assert np.all(np.isfinite(np.asarray(nxt.obs)))


def test_wrong_action_shape_raises_value_error(h_traced):
    h, key = h_traced, jax.random.key(0)
    state = h.reset_shapes()
    with pytest.raises(ValueError, match="action"):  # raised at trace time: no compile needed
        jax.eval_shape(h.env.step, key, state, jnp.zeros(h.env.action_size + 1), h.params)


def test_disturbance_direction_matches_disturbance_shape(h):
    key = jax.random.key(0)
    state = h.reset(key, h.params)
    direction = h.env.disturbance_direction(state, sample_action(h.env, key))
    assert jnp.shape(direction) == jnp.shape(h.params.disturbance)


if __name__ == "__main__":  # the MJX batched program in its own process (see its test)
    _keys, _actions, _rows = batched_rows(Harness(sys.argv[1]))
    np.savez(
        sys.argv[2],
        keys=np.asarray(jax.random.key_data(_keys)),
        actions=_actions,
        leaves=len(_rows[0]),
        **{f"row{i}_{j}": leaf for i, row in zip(ROWS, _rows) for j, leaf in enumerate(row)},
    )
