"""Learning (marker slow): LAC (value) and SAC (cost) balance ``cartpole-cost``.

Budget: 8000 env steps, 1 gradient step per env step (m = k = 100), 64-64 networks (the
HAN code's width, notes §1.2; the thesis's 256-256 learns too but costs 8x the CPU time).
Untrained policies fall after 15-40 steps (episode cost 80-165); a balancing policy that
stays near its random start position costs ~20 over the 250-step episode.
"""

from __future__ import annotations

import dataclasses

import jax
import pytest

from envs_jax.registry import make
from lyajax import metrics as M
from lyajax.agents import lac, sac
from lyajax.train.off_policy import OffPolicyConfig, make_train

BUDGET = OffPolicyConfig(
    num_envs=1, total_steps=8000, steps_per_iter=100, grad_steps_per_iter=100,
    eval_every=2000, eval_episodes=10,
)  # fmt: skip
MAX_COST = 60.0


def _final_eval(agent_cfg, module, seed=0):
    env, params = make("cartpole-cost")
    agent = module.make(env.obs_size, env.action_size, agent_cfg)
    _, m = jax.jit(make_train(env, params, agent, BUDGET).train)(jax.random.key(seed))
    return env.max_steps, float(m[M.EVAL_LENGTH][-1]), float(m[M.EVAL_COST][-1])


@pytest.mark.slow
def test_lac_value_balances_cartpole():
    cfg = dataclasses.replace(
        lac.default_config("cartpole-cost"), actor_hidden=(64, 64), lyapunov_hidden=(64, 64)
    )
    max_steps, length, cost = _final_eval(cfg, lac)
    assert length == max_steps, (length, cost)
    assert cost < MAX_COST, (length, cost)


@pytest.mark.slow
def test_sac_cost_balances_cartpole():
    cfg = dataclasses.replace(sac.default_config("cartpole-cost"), hidden=(64, 64))
    max_steps, length, cost = _final_eval(cfg, sac)
    assert length == max_steps, (length, cost)
    assert cost < MAX_COST, (length, cost)
