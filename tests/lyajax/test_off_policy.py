"""The off-policy trainer: transfer guard, determinism, vmap/chunk invariance, bad input."""

from __future__ import annotations

from dataclasses import replace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.base import make_state
from lyajax import metrics as M
from lyajax.agents import lac, sac
from lyajax.train.off_policy import OffPolicyConfig, make_train

#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``trainer``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_off_policy")


class ConstCostEnv:
    """A one-state toy env: obs is always 0, cost ``c`` every step, no terminal.

    Episodes are truncated (bootstrapped) after ``max_steps``; the safety cost is 1 on
    odd steps when ``edge`` is set, else 0. Value of any policy: c / (1 - gamma).
    """

    name = "const-cost"
    obs_size = 2
    action_size = 1

    def __init__(self, cost: float = 1.0, max_steps: int = 20, edge: bool = False):
        self.cost, self.max_steps, self.edge = cost, max_steps, edge

    def default_params(self):
        return ()

    def _state(self, t, safety=0.0):
        return make_state(
            jnp.zeros(2), jnp.zeros(()), reward=-self.cost * (t > 0), cost=self.cost * (t > 0),
            safety_cost=safety, truncated=t >= self.max_steps, t=t, info={"violation": safety},
        )  # fmt: skip

    def reset(self, key, params):
        return self._state(jnp.zeros((), jnp.int32))

    def step(self, key, state, action, params):
        t = state.t + 1
        safety = jnp.where(self.edge, (t % 2).astype(jnp.float32), 0.0)
        return self._state(t, safety)


TINY_LAC = lac.Config(actor_hidden=(8,), lyapunov_hidden=(8,), lyapunov_features=4)
TINY_SAC = sac.Config(hidden=(8,), target_entropy=-1.0)
SMALL = OffPolicyConfig(
    num_envs=2, total_steps=160, steps_per_iter=20, grad_steps_per_iter=3, batch_size=16,
    buffer_size=100, warmup_steps=60, eval_every=40, eval_episodes=2, edge_buffer_size=50,
    edge_batch_size=8, edge_min_size=4,
)  # fmt: skip


@pytest.fixture(scope="module")
def trainer():
    env = ConstCostEnv(edge=True)
    return make_train(env, (), lac.make(2, 1, TINY_LAC), SMALL)


@pytest.fixture(scope="module")
def jitted(trainer):
    return {
        "train": jax.jit(trainer.train),
        "init": jax.jit(trainer.init),
        "run2": jax.jit(lambda c: trainer.run(c, 2)),
        "vtrain": jax.jit(jax.vmap(trainer.train)),
    }


@pytest.fixture(scope="module")
def one_shot(jitted):
    return jitted["train"](jax.random.key(3))


def _leaves_equal(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        if jnp.issubdtype(x.dtype, jax.dtypes.prng_key):
            x, y = jax.random.key_data(x), jax.random.key_data(y)
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_metrics_names_and_shapes(trainer, one_shot):
    _, m = one_shot
    assert trainer.num_evals == 4 and trainer.steps_per_eval == 40
    for name in M.EVAL_NAMES + (M.ENV_STEPS, M.EDGE_BUFFER_SIZE, M.LYAPUNOV_LOSS, M.ALPHA3):
        assert m[name].shape == (4,), name
    np.testing.assert_array_equal(m[M.ENV_STEPS], [40, 80, 120, 160])
    np.testing.assert_allclose(m[M.EVAL_LENGTH], 20.0)
    np.testing.assert_allclose(m[M.EVAL_COST], 20.0)  # 20 steps of cost 1
    # every other transition has safety cost 1 -> half of the steps enter D_c (capacity 50)
    np.testing.assert_array_equal(m[M.EDGE_BUFFER_SIZE], [20, 40, 50, 50])
    # the first chunk is pure warm-up: no update, metrics reduce to 0, lambda untouched
    assert float(m[M.LYAPUNOV_LOSS][0]) == 0.0 and float(m[M.LYAPUNOV_LOSS][1]) > 0.0
    assert all(np.isfinite(np.asarray(v)).all() for v in m.values())
    assert M.DIVERGED not in m and M.EVAL_DIVERGED not in m  # the env has no info["diverged"]


def test_edge_buffer_is_capped_at_the_budget_like_the_main_buffer():
    """An edge buffer larger than the budget could never fill: it gets the budget's slots."""
    big = replace(SMALL, edge_buffer_size=1_000_000)
    assert big.edge_capacity == 160 and SMALL.edge_capacity == 50
    trainer = make_train(ConstCostEnv(edge=True), (), lac.make(2, 1, TINY_LAC), big)
    carry = jax.eval_shape(trainer.init, jax.random.key(0))
    assert carry.edge.data.obs.shape[0] == 160
    assert carry.buffer.data.obs.shape[:2] == (50, 2)  # main: min(100, 160) slots in 2 envs


def test_transfer_guard(jitted):
    key = jax.device_put(jax.random.key(1))
    jitted["train"](key)  # compile (and constant transfers) outside the guard
    with jax.transfer_guard("disallow"):
        carry, m = jitted["train"](key)
        jax.block_until_ready(m)


def test_deterministic(jitted, one_shot):
    again = jitted["train"](jax.random.key(3))
    _leaves_equal(one_shot, again)
    other = jitted["train"](jax.random.key(4))
    assert not np.array_equal(one_shot[0].agent.actor[0]["w"], other[0].agent.actor[0]["w"])


def test_chunked_equals_one_shot(jitted, one_shot):
    carry = jitted["init"](jax.random.key(3))
    carry, m1 = jitted["run2"](carry)
    carry, m2 = jitted["run2"](carry)
    _leaves_equal(one_shot[0], carry)
    _leaves_equal(one_shot[1], jax.tree.map(lambda a, b: jnp.concatenate([a, b]), m1, m2))


def test_vmapped_seeds_equal_separate_runs(jitted):
    keys = jax.random.split(jax.random.key(7), 2)
    carry_v, m_v = jitted["vtrain"](keys)
    for i in range(2):
        carry_i, m_i = jitted["train"](keys[i])
        for a, b in zip(
            jax.tree.leaves((carry_i.agent, m_i)), jax.tree.leaves((carry_v.agent, m_v))
        ):
            np.testing.assert_allclose(np.asarray(b[i]), np.asarray(a), rtol=2e-5, atol=1e-6)


def test_vmapped_hparams_equal_separate_runs(trainer):
    base = TINY_LAC.hparams(1)
    hb = jax.tree.map(lambda x: jnp.stack([x, x]), base)
    hb = hb._replace(lr_actor=jnp.array([1e-4, 1e-2]), alpha3=jnp.array([1.0, 0.2]))
    keys = jax.random.split(jax.random.key(0), 2)
    f = jax.jit(jax.vmap(trainer.train))
    _, m_v = f(keys, hb)
    for i in range(2):
        h_i = jax.tree.map(lambda x: x[i], hb)
        _, m_i = jax.jit(trainer.train)(keys[i], h_i)
        np.testing.assert_allclose(m_v[M.ACTOR_LOSS][i], m_i[M.ACTOR_LOSS], rtol=2e-5, atol=1e-6)
        np.testing.assert_allclose(m_v[M.ALPHA3][i][1:], float(hb.alpha3[i]), rtol=1e-6)


def test_lr_decay_metric(one_shot):
    _, m = one_shot
    # lr_scale = 1 - (env steps before the iteration) / budget, averaged over the updating
    # iterations of a chunk: chunk 2 updates at 40 and 60 steps, chunk 3 at 80, 100, ...
    np.testing.assert_allclose(m[M.LEARNING_RATE_SCALE][1:], [0.6875, 0.4375, 0.1875], atol=1e-6)


def test_sac_runs_in_the_same_loop():
    env = ConstCostEnv()
    cfg = OffPolicyConfig(
        num_envs=1, total_steps=60, steps_per_iter=10, grad_steps_per_iter=2, batch_size=8,
        buffer_size=60, warmup_steps=10, eval_every=30, eval_episodes=1,
    )  # fmt: skip
    _, m = jax.jit(make_train(env, (), sac.make(2, 1, TINY_SAC), cfg).train)(jax.random.key(0))
    assert m[M.CRITIC_LOSS].shape == (2,) and float(m[M.EDGE_BUFFER_SIZE][-1]) == 0.0
    assert np.isfinite(np.asarray(m[M.CRITIC_LOSS])).all()


def test_per_iteration_resets_for_costly_envs():
    """An env with ``costly_reset`` trains with one reset state per env per iteration (auto);
    ConstCostEnv's reset is deterministic, so the stored truncation flags (every 7th step of
    each env, i.e. episodes restart at t = 0) are the same per step or per iteration."""

    class Costly(ConstCostEnv):
        costly_reset = True

    cfg = OffPolicyConfig(
        num_envs=2, total_steps=120, steps_per_iter=40, grad_steps_per_iter=1, batch_size=8,
        buffer_size=120, warmup_steps=40, eval_every=120, eval_episodes=1,
    )  # fmt: skip
    flags = {}
    for env, mode in ((Costly(max_steps=7), "auto"), (ConstCostEnv(max_steps=7), "per_step")):
        trainer = make_train(env, (), sac.make(2, 1, TINY_SAC), replace(cfg, reset_mode=mode))
        carry, m = jax.jit(trainer.train)(jax.random.key(0))
        assert np.isfinite(np.asarray(m[M.CRITIC_LOSS])).all()
        flags[mode] = np.asarray(carry.buffer.data.truncated)  # [rows, envs]
    np.testing.assert_array_equal(flags["auto"], flags["per_step"])
    assert flags["auto"].sum() == 2 * (60 // 7)  # 60 steps per env: 8 episode ends each


def test_per_iteration_resets_replace_the_placeholders_before_the_first_step():
    """With per-iteration resets the carry starts from zero placeholders (the program holds
    one ``env.reset``); the first stored transition of every env must start from a real
    reset state (obs 1 here, where the placeholder and every later step have obs 0), and
    the evaluation must start from drawn reset states too."""

    class MarkedReset(ConstCostEnv):
        costly_reset = True

        def reset(self, key, params):
            return super().reset(key, params)._replace(obs=jnp.ones(2))

    cfg = OffPolicyConfig(
        num_envs=2, total_steps=40, steps_per_iter=20, grad_steps_per_iter=1, batch_size=8,
        buffer_size=40, warmup_steps=20, eval_every=20, eval_episodes=3,
    )  # fmt: skip
    trainer = make_train(MarkedReset(max_steps=7), (), sac.make(2, 1, TINY_SAC), cfg)
    carry, m = jax.jit(trainer.train)(jax.random.key(0))
    obs = np.asarray(carry.buffer.data.obs)  # [rows, envs, 2]
    np.testing.assert_array_equal(obs[0], np.ones((2, 2)))
    np.testing.assert_array_equal(np.asarray(carry.eval_start.obs), np.ones((3, 2)))
    np.testing.assert_array_equal(np.asarray(m[M.EVAL_LENGTH]), [7.0, 7.0])


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(batch_size=512, buffer_size=256), r"batch_size = 512 .*\[1, 256\]"),
        (dict(num_envs=3, steps_per_iter=100), r"steps_per_iter = 100 must be a multiple"),
        (dict(total_steps=100, eval_every=2048), r"total_steps = 100 is below"),
        (dict(grad_steps_per_iter=0), r"grad_steps_per_iter = 0"),
        (dict(warmup_steps=-1), r"warmup_steps = -1"),
        (dict(edge_buffer_size=100, edge_batch_size=200), r"edge_batch_size = 200"),
        (dict(horizon=10, buffer_size=8, batch_size=4, total_steps=4096), r"horizon = 10"),
        (dict(reset_mode="never"), r"reset_mode = 'never'"),
    ],
)
def test_bad_config_rejected(kw, match):
    with pytest.raises(ValueError, match=match):
        OffPolicyConfig(**kw)


def test_bad_agent_config_rejected():
    with pytest.raises(ValueError, match=r"lac\.Config\.lr_actor = -0.001 .*\[0, 1\]"):
        lac.Config(lr_actor=-1e-3)
    with pytest.raises(ValueError, match=r"lac\.Config\.alpha3 = 1.0 .*\[0, 1\)"):
        lac.Config(lyapunov="cost", alpha3=1.0)
    with pytest.raises(ValueError, match=r"sac\.Config\.objective = 'profit'"):
        sac.Config(objective="profit")
    with pytest.raises(ValueError, match="OffPolicyConfig"):
        make_train(ConstCostEnv(), (), lac.make(2, 1, TINY_LAC), dict(num_envs=1))


@pytest.mark.parametrize("deterministic", [True, False])
def test_deterministic_collection_stores_the_policy_mean(deterministic):
    """The first iteration (before any gradient step) is collected by the initial actor."""
    cfg = replace(SMALL, warmup_steps=0, deterministic_collection=deterministic)
    agent = lac.make(2, 1, TINY_LAC)
    tr = make_train(ConstCostEnv(), (), agent, cfg)
    carry = jax.jit(tr.init)(jax.random.key(0))
    after, _ = jax.jit(lambda c: tr.run(c, 1))(carry)
    first = after.buffer.data.action[: cfg.steps_per_iter // cfg.num_envs]  # [10, 2, 1]
    mean, _ = agent.act(jax.random.key(1), carry.agent, jnp.zeros(2), True)
    same = np.allclose(np.asarray(first), np.asarray(mean), atol=1e-6)
    assert same == deterministic
