"""Learning on CPU (marker slow): PPO lowers the per-step cost on cartpole-cost; LPPO on
point-circle keeps the safety cost far below PPO's at the same budget.

Budgets (one seed each, 16 envs x 128 steps per iteration, the Table 5-1 / baselines
defaults otherwise) were chosen from runs with 2 seeds: PPO's point-circle training safety
cost stays at ~400-550 per episode while LPPO's falls to ~40-75 by 200k steps. Exact zero
safety cost in evaluation is NOT asserted: at these CPU budgets LPPO with the thesis's
settings does not reach it reliably (see the module docstring of lyajax.agents.lppo).
"""

import jax
import numpy as np
import pytest

import envs_jax
from lyajax.agents import lppo, ppo
from lyajax.train.on_policy import OnPolicyConfig, make_train

pytestmark = pytest.mark.slow


def _train(name, module, total, seed=0):
    env, params = envs_jax.make(name)
    agent = module.make(env.obs_size, env.action_size, module.default_config(name))
    loop = OnPolicyConfig(
        num_envs=16, unroll_length=128, total_steps=total, eval_every=total // 5, eval_episodes=20
    )
    trainer = make_train(env, params, agent, loop)
    _, metrics = jax.jit(trainer.train)(jax.random.key(seed))
    return {k: np.asarray(v) for k, v in metrics.items()}


def test_ppo_improves_on_cartpole_cost():
    # reward = -c with failure terminations: the episode sum rewards falling early, so the
    # per-step cost c = (x/10)^2 + 20 (theta/theta_thr)^2 of the evaluation is what must fall
    m = _train("cartpole-cost", ppo, 100_000)
    per_step = m["eval/cost"] / np.maximum(m["eval/length"], 1.0)
    assert np.isfinite(per_step).all()
    # measured (seed 0): 0.139 -> 0.102, 0.090, 0.099, 0.108 (all episodes last 250 steps);
    # centring the cart from x ~ U(-5, 5) needs more than 1e5 steps, so the margin is 15%
    assert per_step[-2:].mean() < 0.85 * per_step[0], (per_step, m["eval/length"])


@pytest.fixture(scope="module")
def point_circle_runs():
    return _train("point-circle", ppo, 160_000), _train("point-circle", lppo, 160_000)


def test_ppo_violates_on_point_circle(point_circle_runs):
    m, _ = point_circle_runs
    assert m["eval/violation_rate"][-1] > 0.5
    assert m["eval/safety_cost"][-1] > 50.0


def test_lppo_keeps_safety_cost_far_below_ppo(point_circle_runs):
    m_ppo, m_lppo = point_circle_runs
    ppo_cost = m_ppo["train/episode_safety_cost"][-2:].mean()
    lppo_cost = m_lppo["train/episode_safety_cost"][-2:].mean()
    assert lppo_cost < 0.3 * ppo_cost, (lppo_cost, ppo_cost)
    assert m_lppo["eval/safety_cost"][-1] < 0.3 * m_ppo["eval/safety_cost"][-1]
    assert m_lppo["train/alpha3"][-1] > 1e-3  # the eq. (4-13) schedule has climbed
