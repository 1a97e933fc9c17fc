"""Replay and edge buffers: ring semantics, sampling support, N-step cost sums."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from lyajax import buffers as B
from lyajax.losses.returns import horizon_sum
from lyajax.types import Transition


def _tr(n: int, cost, done=None, obs=None) -> Transition:
    cost = jnp.asarray(cost, jnp.float32).reshape(n)
    done = jnp.zeros(n) if done is None else jnp.asarray(done, jnp.float32)
    obs = jnp.zeros((n, 1)) if obs is None else jnp.asarray(obs, jnp.float32).reshape(n, 1)
    return Transition(
        obs=obs, action=jnp.zeros((n, 1)), reward=-cost, cost=cost, safety_cost=cost,
        next_obs=obs, terminated=done, truncated=jnp.zeros(n),
    )  # fmt: skip


EXAMPLE = jax.tree.map(lambda x: x[0], _tr(1, [0.0]))


def test_replay_ring_overwrites_oldest_row():
    st = B.replay_init(EXAMPLE, rows=3, num_envs=2)
    for t in range(5):  # rows hold t = 3, 4, 2 after wrapping
        st = B.replay_add(st, _tr(2, [t, 10 + t]))
    assert int(st.rows) == 3 and int(st.ptr) == 2 and int(B.replay_size(st)) == 6
    np.testing.assert_array_equal(st.data.cost, [[3, 13], [4, 14], [2, 12]])
    batch, none = B.replay_sample(jax.random.key(0), st, 500)
    assert none is None and batch.cost.shape == (500,)
    assert set(np.asarray(batch.cost).tolist()) == {2.0, 3.0, 4.0, 12.0, 13.0, 14.0}


def test_replay_sample_only_written_rows():
    st = B.replay_init(EXAMPLE, rows=10, num_envs=1)
    for t in range(3):
        st = B.replay_add(st, _tr(1, [t + 1]))
    batch, _ = B.replay_sample(jax.random.key(1), st, 300)
    assert set(np.asarray(batch.cost).tolist()) == {1.0, 2.0, 3.0}


def test_horizon_sums_match_reference_loop():
    # one env, two episodes: costs 1..4 (ends at t=3), then 5..8 (ends at t=7); N = 3
    costs = np.arange(1, 9, dtype=np.float32)
    dones = np.array([0, 0, 0, 1, 0, 0, 0, 1], np.float32)
    expected = np.array([1 + 2 + 3, 2 + 3 + 4, 3 + 4 + 4, 4 + 4 + 4, 5 + 6 + 7, 6 + 7 + 8, 0, 0])
    ref = np.asarray(horizon_sum(jnp.asarray(costs), jnp.asarray(dones), 3))
    np.testing.assert_allclose(ref[:6], expected[:6])
    st = B.replay_init(EXAMPLE, rows=8, num_envs=1)
    for t in range(8):
        st = B.replay_add(st, _tr(1, [costs[t]], done=[dones[t]], obs=[t]))
    batch, hsum = B.replay_sample(jax.random.key(2), st, 400, horizon=3)
    t_idx = np.asarray(batch.obs[:, 0]).astype(int)
    assert t_idx.max() == 5 and t_idx.min() == 0  # the newest N-1 rows are never sampled
    np.testing.assert_allclose(np.asarray(hsum), expected[t_idx])


def test_horizon_sums_after_wraparound():
    st = B.replay_init(EXAMPLE, rows=4, num_envs=1)
    for t in range(6):  # rows now hold t = 4, 5, 2, 3 ; oldest t = 2
        st = B.replay_add(st, _tr(1, [t], obs=[t]))
    batch, hsum = B.replay_sample(jax.random.key(3), st, 200, horizon=2)
    t_idx = np.asarray(batch.obs[:, 0]).astype(int)
    assert set(t_idx.tolist()) == {2, 3, 4}
    np.testing.assert_allclose(np.asarray(hsum), 2 * t_idx + 1)


def test_edge_buffer_keeps_only_masked_in_order_and_wraps():
    st = B.edge_init(EXAMPLE, capacity=4)
    st = B.edge_add(st, _tr(3, [1, 2, 3]), jnp.array([True, False, True]))
    assert int(st.size) == 2 and int(st.ptr) == 2
    np.testing.assert_array_equal(st.data.cost[:2], [1, 3])
    st = B.edge_add(st, _tr(3, [4, 5, 6]), jnp.array([True, True, True]))
    assert int(st.size) == 4 and int(st.ptr) == 1
    np.testing.assert_array_equal(st.data.cost, [6, 3, 4, 5])  # 1 was overwritten by 6
    sample = B.edge_sample(jax.random.key(0), st, 200)
    assert set(np.asarray(sample.cost).tolist()) == {3.0, 4.0, 5.0, 6.0}


def test_buffers_jit_and_vmap_over_seeds():
    def fill(key):
        st = B.replay_init(EXAMPLE, rows=4, num_envs=2)
        st = B.replay_add(st, _tr(2, jax.random.uniform(key, (2,))))
        return B.replay_sample(key, st, 5)[0].cost

    out = jax.jit(jax.vmap(fill))(jax.random.split(jax.random.key(0), 3))
    assert out.shape == (3, 5)
    np.testing.assert_array_equal(out[1], fill(jax.random.split(jax.random.key(0), 3)[1]))
