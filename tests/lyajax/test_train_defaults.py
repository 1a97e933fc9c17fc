"""Parallel envs per seed on costly envs (``lyajax.train.defaults``), keeping what the thesis
fixes per update; classic envs keep the thesis-exact single env."""

import dataclasses

import pytest

from lyajax.agents import lac, lppo, lsac, ppo, sac, sppo, ssac
from lyajax.train import defaults
from lyajax.train.off_policy import OffPolicyConfig
from lyajax.train.on_policy import OnPolicyConfig

MJX = ("halfcheetah-safe", "halfcheetah-safe-fast", "ant-safe", "fetch-reach-fingers")


@pytest.mark.parametrize("name", MJX + ("brax:ant",))
def test_costly_envs_get_parallel_envs_with_the_thesis_update(name):
    off, thesis_off = defaults.off_policy_config(name), OffPolicyConfig()
    assert off.num_envs == defaults.OFF_POLICY_ENVS > 1
    for field in ("steps_per_iter", "grad_steps_per_iter", "batch_size", "warmup_steps"):
        assert getattr(off, field) == getattr(thesis_off, field), field
    assert off.env_steps_per_iter * off.num_envs == thesis_off.steps_per_iter  # k = 100
    on, thesis_on = defaults.on_policy_config(name), OnPolicyConfig()
    assert on.num_envs == defaults.ON_POLICY_ENVS > 1
    assert on.steps_per_iteration == thesis_on.steps_per_iteration == 2048
    assert on.iterations_per_eval == thesis_on.iterations_per_eval


@pytest.mark.parametrize("name", ("cartpole-cost", "point-circle", "quadrotor-cost"))
def test_classic_envs_keep_the_single_env_loop(name):
    assert defaults.off_policy_config(name) == OffPolicyConfig()
    assert defaults.on_policy_config(name) == OnPolicyConfig()


def test_explicit_fields_win_and_num_envs_1_is_the_thesis_loop():
    assert defaults.off_policy_config("ant-safe", num_envs=1) == OffPolicyConfig()
    on = defaults.on_policy_config("ant-safe", num_envs=1, unroll_length=2048)
    assert on == OnPolicyConfig()


def test_every_agent_default_uses_them_and_keeps_its_own_fields():
    for mod in (sac, lac, lsac, ssac):
        tc = mod.default_train_config("halfcheetah-safe")
        assert tc.num_envs == defaults.OFF_POLICY_ENVS and tc.batch_size == 256
        assert mod.default_train_config("cartpole-cost").num_envs == 1
    assert lsac.default_train_config("ant-safe").edge_buffer_size == 1_000_000
    assert ssac.default_train_config("ant-safe").total_steps == 1_000_000
    for mod in (ppo, lppo, sppo):
        tc = mod.default_train_config("ant-safe")
        assert (tc.num_envs, tc.unroll_length) == (32, 64)
        assert mod.default_train_config("point-circle") == OnPolicyConfig()
    # the agents' minibatch count (Table 5-1) still divides the 2048-transition rollout
    assert 2048 % ppo.default_config("halfcheetah-safe").num_minibatches == 0
    assert dataclasses.replace(lsac.default_train_config("ant-safe"), num_envs=1).num_envs == 1
