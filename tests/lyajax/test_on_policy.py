"""The on-policy loop: no host transfers, determinism, vmapped seeds, chunked == one-shot,
episode-safety-cost bookkeeping, and bad settings rejected before compiling."""

import dataclasses
import re
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs_jax.base import check_action, make_state
from lyajax.agents import lppo, ppo
from lyajax.train.on_policy import OnPolicyConfig, make_train
from lyajax.types import Agent

#: One xdist worker runs the module (``--dist loadgroup``): its module-scoped fixtures
#: (``trainer``, ...) are built and compiled once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_on_policy")


class DriftEnv:
    """1-D point x' = x + 0.3 a; reward -x^2, safety cost max(|x| - 1, 0), terminal |x| > 3,
    horizon 10 (TimeLimit folded in), so both episode ends occur in a short rollout."""

    name = "drift"
    obs_size = 2
    action_size = 1
    max_steps = 10

    def default_params(self):
        return jnp.float32(0.3)

    def reset(self, key, params):
        x = jax.random.uniform(key, (), minval=-2.0, maxval=2.0)
        return make_state(jnp.stack([x, 0.0]), x, info={"violation": 0.0})

    def step(self, key, state, action, params):
        a = jnp.clip(check_action(action, 1, self.name)[0], -1.0, 1.0)
        x = state.sim + params * a
        t = state.t + 1
        return make_state(
            jnp.stack([x, t / self.max_steps]),
            x,
            reward=-(x**2),
            cost=x**2,
            safety_cost=jnp.maximum(jnp.abs(x) - 1.0, 0.0),
            terminated=jnp.abs(x) > 3.0,
            truncated=t >= self.max_steps,
            t=t,
            info={"violation": (jnp.abs(x) > 1.0).astype(jnp.float32)},
        )


ENV = DriftEnv()
LOOP = OnPolicyConfig(num_envs=4, unroll_length=16, total_steps=4 * 16 * 4, eval_every=128)


@pytest.fixture(scope="module")
def trainer():
    cfg = dataclasses.replace(lppo.Config(), num_minibatches=4, num_epochs=2, hidden=(16, 16))
    agent = lppo.make(ENV.obs_size, ENV.action_size, cfg)
    return make_train(ENV, ENV.default_params(), agent, LOOP)


@pytest.fixture(scope="module")
def train_fn(trainer):
    return jax.jit(trainer.train)


@pytest.fixture(scope="module")
def seeds_result(train_fn):
    key = jax.random.key(3)
    return train_fn(key)


def test_shapes_and_metric_names(trainer, seeds_result):
    _, metrics = seeds_result
    assert trainer.num_evals == 2 and trainer.steps_per_eval == 128
    for name in (
        "eval/return",
        "eval/cost",
        "eval/safety_cost",
        "eval/violation_rate",
        "eval/length",
        "train/lagrange_multiplier",
        "train/alpha3",
        "train/lyapunov_loss",
        "train/episode_safety_cost",
        "train/lr_scale",
        "env_steps",
    ):
        assert metrics[name].shape == (2,), name
        assert np.all(np.isfinite(np.asarray(metrics[name]))), name
    np.testing.assert_array_equal(np.asarray(metrics["env_steps"]), [128, 256])
    # 4 iterations in all, the lr scale at the start of each: 1, .75 | .5, .25
    np.testing.assert_allclose(np.asarray(metrics["train/lr_scale"]), [0.875, 0.375])
    assert "train/diverged" not in metrics and "eval/diverged" not in metrics  # no such flag


def test_no_host_transfers_and_deterministic(train_fn, seeds_result):
    key = jax.random.key(3)
    with jax.transfer_guard("disallow"):
        _, again = train_fn(key)
        jax.block_until_ready(again)
    for k, v in seeds_result[1].items():
        np.testing.assert_array_equal(np.asarray(v), np.asarray(again[k]), err_msg=k)


def test_chunked_equals_one_shot(trainer, seeds_result):
    run = jax.jit(trainer.run, static_argnums=1)
    carry = jax.jit(trainer.init)(jax.random.key(3))
    carry, m1 = run(carry, 1)
    _, m2 = run(carry, 1)
    for k, v in seeds_result[1].items():
        np.testing.assert_array_equal(np.asarray(v), np.concatenate([m1[k], m2[k]]), err_msg=k)


def test_vmapped_seeds_equal_separate_runs(trainer, train_fn):
    keys = jax.random.split(jax.random.key(7), 2)
    _, batched = jax.jit(jax.vmap(trainer.train))(keys)
    for i in range(2):
        _, single = train_fn(keys[i])
        for k in ("eval/return", "train/lagrange_multiplier", "train/policy_loss"):
            np.testing.assert_allclose(
                np.asarray(batched[k][i]), np.asarray(single[k]), rtol=2e-5, atol=1e-6, err_msg=k
            )


def test_vmapped_hparams_sweep(trainer):
    base = lppo.Config().hparams()
    hp = jax.tree.map(lambda x: jnp.stack([x, x]), base)
    hp = hp._replace(lagrange_lr=jnp.array([0.0, 1.0], jnp.float32))
    keys = jnp.stack([jax.random.key(1)] * 2)
    _, m = jax.jit(jax.vmap(trainer.train))(keys, hp)
    lam = np.asarray(m["train/lagrange_multiplier"])
    np.testing.assert_allclose(lam[0], 1.0)  # lagrange_lr 0: lambda stays at its init
    assert not np.allclose(lam[1], 1.0)


def test_episode_safety_cost_bookkeeping():
    """Rollout.episode_safety_cost = mean summed b of the episodes that ended in it, with the
    running sums carried across iterations; checked against numpy on the same transitions."""

    def update(key, state, rollout, lr_scale):
        tr = rollout.transitions
        return state, {
            "b": tr.safety_cost,
            "done": jnp.maximum(tr.terminated, tr.truncated),
            "episode_safety_cost": rollout.episode_safety_cost,
            "episodes_ended": rollout.episodes_ended,
        }

    act = lambda key, state, obs, deterministic=False: (jnp.ones((1,)), {})
    agent = Agent(init=lambda key, hp=None: jnp.zeros(()), act=act, update=update)
    loop = OnPolicyConfig(num_envs=3, unroll_length=7, total_steps=42, eval_every=21)
    trainer = make_train(ENV, ENV.default_params(), agent, loop)
    run = jax.jit(trainer.run, static_argnums=1)
    carry = trainer.init(jax.random.key(0))
    running = np.zeros(3)
    total_ended = 0
    for _ in range(6):  # one iteration per chunk: metrics are that iteration's values
        carry, m = run(carry, 1)
        b, done = np.asarray(m["b"][0]), np.asarray(m["done"][0])
        sums = []
        for t in range(7):
            running += b[t]
            sums += list(running[done[t] > 0])
            running[done[t] > 0] = 0.0
        total_ended += len(sums)
        assert float(m["episodes_ended"][0]) == len(sums)
        expected = np.mean(sums) if sums else 0.0
        assert float(m["episode_safety_cost"][0]) == pytest.approx(expected, rel=1e-5, abs=1e-6)
    assert total_ended > 0 and np.any(running > 0)  # episodes straddle rollouts


def test_bad_loop_settings_rejected_before_compiling():
    with pytest.raises(ValueError, match="num_envs"):
        OnPolicyConfig(num_envs=0)
    with pytest.raises(ValueError, match="total_steps"):
        OnPolicyConfig(num_envs=4, unroll_length=16, total_steps=10)
    agent = ppo.make(ENV.obs_size, ENV.action_size, ppo.Config(num_minibatches=5))
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"num_minibatches = 5 does not divide.*T\*N = 64"):
        make_train(ENV, ENV.default_params(), agent, LOOP)
    assert time.perf_counter() - t0 < 10.0  # an abstract trace, nothing compiled


def test_per_iteration_resets_restart_from_the_iterations_reset_states():
    """reset_mode="per_iteration": every episode that ends in an iteration restarts from one of
    the iteration's N reset states (env i from state i), so the next obs after an end is one of
    at most N values per iteration; per_step draws a new start at every end."""

    def update(key, state, rollout, lr_scale):
        tr = rollout.transitions
        return state, {"obs": tr.obs[..., 0], "done": jnp.maximum(tr.terminated, tr.truncated)}

    act = lambda key, state, obs, deterministic=False: (jnp.ones((1,)), {})
    agent = Agent(init=lambda key, hp=None: jnp.zeros(()), act=act, update=update)
    starts = {}
    for mode in ("per_iteration", "per_step"):
        loop = OnPolicyConfig(
            num_envs=2, unroll_length=30, total_steps=60, eval_every=60, reset_mode=mode
        )
        _, m = jax.jit(make_train(ENV, ENV.default_params(), agent, loop).train)(jax.random.key(0))
        obs, done = np.asarray(m["obs"][0]), np.asarray(m["done"][0])  # [T, N]
        starts[mode] = [{float(obs[t + 1, i]) for t in range(29) if done[t, i]} for i in range(2)]
    # with DriftEnv's 10-step horizon each env ends 2-3 times in 30 steps
    assert all(len(s) == 1 for s in starts["per_iteration"])
    assert all(len(s) >= 2 for s in starts["per_step"])
    with pytest.raises(ValueError, match="reset_mode"):
        OnPolicyConfig(reset_mode="never")


def test_per_iteration_resets_share_one_reset_and_start_from_real_states():
    """With per-iteration resets the program holds ONE ``env.reset`` (the iteration's draw
    of 2N + E states) instead of three (initial states, auto-resets, evaluation); the
    zero placeholders of the carry are replaced before the first step, and the evaluation
    starts from drawn reset states. The trainers wrap the env in ``TraceOnce``, so every
    reset / step call site is one ``call @reset`` / ``call @step`` in the lowered program."""

    def update(key, state, rollout, lr_scale):
        return state, {"obs0": rollout.transitions.obs[0]}  # [N, 2] first step of the unroll

    act = lambda key, state, obs, deterministic=False: (jnp.ones((1,)), {})
    agent = Agent(init=lambda key, hp=None: jnp.zeros(()), act=act, update=update)
    sites = {}
    for mode in ("per_iteration", "per_step"):
        loop = OnPolicyConfig(
            num_envs=3, unroll_length=5, total_steps=30, eval_every=15, eval_episodes=4,
            reset_mode=mode,
        )  # fmt: skip
        fn = jax.jit(make_train(ENV, ENV.default_params(), agent, loop).train)
        text = fn.lower(jax.random.key(0)).as_text()
        count = lambda f: len(re.findall(rf"call @{f}(_\d+)?\(", text))
        sites[mode] = (count("reset"), count("step"))
        if mode == "per_iteration":
            carry, m = fn(jax.random.key(0))
    # per_step: initial reset, auto-reset inside env_step, evaluation reset; two steps each
    assert sites == {"per_iteration": (1, 2), "per_step": (3, 2)}
    obs0 = np.asarray(m["obs0"])[0]  # first iteration: the states the loop started from
    assert np.all(obs0[:, 1] == 0.0) and np.all(np.abs(obs0[:, 0]) < 2.0)
    assert len(set(obs0[:, 0].tolist())) == 3 and np.all(obs0[:, 0] != 0.0)  # not placeholders
    ev = np.asarray(carry.eval_start.obs)
    assert ev.shape == (4, 2) and np.all(ev[:, 1] == 0.0) and len(set(ev[:, 0].tolist())) == 4
    assert np.all(np.asarray(m["eval/length"]) > 0)
