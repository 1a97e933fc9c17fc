"""CPO and LCPO through the on-policy trainer on ``point-circle``: smoke run and learning.

One compiled chunk function per algorithm (``trainer.run(carry, 1)``) serves both the
smoke test (one chunk) and the slow learning test (several chunks from a fresh carry).

Learning settings (cheaper than the code's 10 000-step batches, notes §1.8): 32 envs x 130
steps per iteration, running observation normalisation, critics fitted with 80 Adam steps
at lr 1e-3 per iteration (Ray et al.'s CPO values) instead of the code's 10 at 1e-4, no lr
decay; CPO with threshold d = 0 (the code's CPO config), LCPO with alpha3 held at its bound
0.2 (``alpha3_init = alpha3_max``) so that the decrease condition binds from the start.
"""

import jax
import numpy as np
import pytest

from envs_jax.registry import make as make_env
from lyajax.agents import cpo, lcpo
from lyajax.train.on_policy import OnPolicyConfig, make_train

NUM_ENVS, UNROLL, ITERS_PER_CHUNK, NUM_CHUNKS = 32, 130, 5, 8
FAST_CRITICS = dict(normalize_obs=True, value_lr=1e-3, safety_lr=1e-3, critic_steps=80)
CONFIGS = {
    "cpo": (cpo, dict(FAST_CRITICS)),
    "lcpo": (lcpo, dict(FAST_CRITICS, alpha3_init=0.2)),
}


#: One xdist worker (``--dist loadgroup``) runs both tests of an algorithm: one compile.
@pytest.fixture(
    scope="module",
    params=[pytest.param(n, marks=pytest.mark.xdist_group(f"cpo_runner_{n}")) for n in CONFIGS],
)
def runner(request):
    module, overrides = CONFIGS[request.param]
    env, params = make_env("point-circle")
    agent = module.make(env.obs_size, env.action_size, module.Config(**overrides))
    per_chunk = NUM_ENVS * UNROLL * ITERS_PER_CHUNK
    tc = OnPolicyConfig(
        num_envs=NUM_ENVS,
        unroll_length=UNROLL,
        total_steps=per_chunk * NUM_CHUNKS,
        eval_every=per_chunk,
        eval_episodes=8,
        lr_decay=False,
    )
    trainer = make_train(env, params, agent, tc)
    return request.param, jax.jit(trainer.init), jax.jit(lambda c: trainer.run(c, 1))


def test_smoke_one_chunk_finite_and_deterministic(runner):
    name, init, run1 = runner
    key = jax.random.key(7)
    carry, metrics = run1(init(key))
    for k in (
        "eval/return",
        "eval/safety_cost",
        "train/kl",
        "train/lagrange_multiplier",
        "train/value_loss",
        "train/cpo_case",
        "train/step_fraction",
        "env_steps",
    ):
        assert k in metrics and metrics[k].shape == (1,), k
    for k, v in metrics.items():
        assert np.all(np.isfinite(np.asarray(v))), k
    assert np.all(np.asarray(metrics["train/kl"]) <= 0.01 + 1e-6)
    assert int(metrics["env_steps"][0]) == NUM_ENVS * UNROLL * ITERS_PER_CHUNK
    if name == "lcpo":
        assert "train/alpha3" in metrics and "train/lyapunov_loss" in metrics
    for leaf in jax.tree.leaves(carry.agent_state.params):
        assert np.all(np.isfinite(np.asarray(leaf)))
    _, again = run1(init(key))  # same key, same compiled program: identical metrics
    for k in metrics:
        np.testing.assert_array_equal(np.asarray(metrics[k]), np.asarray(again[k]), err_msg=k)


@pytest.mark.slow
def test_learning_reduces_safety_cost(runner):
    name, init, run1 = runner
    carry = init(jax.random.key(0))
    costs = []
    for _ in range(NUM_CHUNKS):
        carry, metrics = run1(carry)
        costs.append(float(metrics["train/step_safety_cost"][0]))
    first, last = costs[0], float(np.mean(costs[-3:]))
    print(name, "per-step training safety cost by chunk:", np.round(costs, 3))
    assert last < 0.5 * first, (name, costs)
