"""Loop defaults per algorithm (``lyajax.algos.LOOP_DEFAULTS``) and parallel envs per seed
on costly envs (``lyajax.train.defaults``), keeping what the thesis fixes per update;
classic envs keep the thesis-exact single env."""

import dataclasses

import pytest

from lyajax import algos, cli, thesis_budgets
from lyajax.agents import ppo
from lyajax.train import defaults
from lyajax.train.off_policy import OffPolicyConfig
from lyajax.train.on_policy import OnPolicyConfig

MJX = ("halfcheetah-safe", "halfcheetah-safe-fast", "ant-safe", "fetch-reach-fingers")


def test_costly_envs_get_parallel_envs_with_the_thesis_update():
    off, thesis_off = defaults.off_policy_config(True), OffPolicyConfig()
    assert off.num_envs == defaults.OFF_POLICY_ENVS > 1
    for field in ("steps_per_iter", "grad_steps_per_iter", "batch_size", "warmup_steps"):
        assert getattr(off, field) == getattr(thesis_off, field), field
    assert off.env_steps_per_iter * off.num_envs == thesis_off.steps_per_iter  # k = 100
    on, thesis_on = defaults.on_policy_config(True), OnPolicyConfig()
    assert on.num_envs == defaults.ON_POLICY_ENVS > 1
    assert on.steps_per_iteration == thesis_on.steps_per_iteration == 2048
    assert on.iterations_per_eval == thesis_on.iterations_per_eval


def test_other_envs_keep_the_single_env_loop():
    assert defaults.off_policy_config(False) == OffPolicyConfig()
    assert defaults.on_policy_config(False) == OnPolicyConfig()


def test_explicit_fields_win_and_num_envs_1_is_the_thesis_loop():
    assert defaults.off_policy_config(True, num_envs=1) == OffPolicyConfig()
    on = defaults.on_policy_config(True, num_envs=1, unroll_length=2048)
    assert on == OnPolicyConfig()


@pytest.mark.parametrize("name", MJX + ("brax:ant",))
def test_the_command_line_calls_mjx_and_brax_envs_costly(name):
    assert cli.default_configs("sac", algos.module("sac"), name)["train"].num_envs == 20
    assert cli.default_configs("ppo", algos.module("ppo"), name)["train"].num_envs == 32


@pytest.mark.parametrize("name", ("cartpole-cost", "point-circle", "quadrotor-cost"))
def test_the_command_line_keeps_classic_envs_single(name):
    thesis = OffPolicyConfig(total_steps=thesis_budgets.thesis_steps(name))
    assert cli.default_configs("lac", algos.module("lac"), name)["train"] == thesis


def test_envs_outside_the_thesis_keep_the_config_class_budget():
    assert thesis_budgets.thesis_steps("brax:ant") is None
    sac = cli.default_configs("sac", algos.module("sac"), "brax:ant")["train"]
    ppo_ = cli.default_configs("ppo", algos.module("ppo"), "brax:ant")["train"]
    assert sac.total_steps == OffPolicyConfig().total_steps
    assert ppo_.total_steps == OnPolicyConfig().total_steps
    # the task is the name's part before its first "-": car is not cartpole
    assert thesis_budgets.thesis_steps("car") != thesis_budgets.thesis_steps("cartpole-safe")


def test_every_algorithm_has_one_row_of_loop_defaults():
    assert sorted(algos.LOOP_DEFAULTS) == algos.names()
    for name in algos.names():
        family = algos.module(name).FAMILY
        cls = OffPolicyConfig if family == "off_policy" else OnPolicyConfig
        assert type(algos.loop_config(name, "cartpole-safe")) is cls


def test_loop_defaults_keep_each_algorithms_own_fields():
    for name in ("sac", "lac", "lsac", "ssac", "ddpg", "lddpg"):
        tc = algos.loop_config(name, "halfcheetah-safe", costly=True)
        assert tc.num_envs == defaults.OFF_POLICY_ENVS and tc.batch_size == 256
        assert algos.loop_config(name, "cartpole-cost").num_envs == 1
    for name in ("lsac", "lddpg"):  # the edge buffer D_c (notes §1.4)
        tc = algos.loop_config(name, "ant-safe", costly=True)
        assert (tc.edge_buffer_size, tc.edge_min_size) == (1_000_000, 256)
    for name in algos.names():  # the thesis budget of the env, whatever the algorithm (§5-1)
        assert algos.loop_config(name, "cartpole-safe").total_steps == 600_000
        assert algos.loop_config(name, "ant-safe", costly=True).total_steps == 1_000_000
        assert algos.loop_config(name, "halfcheetah-safe", costly=True).total_steps == 10**7
        assert algos.loop_config(name, "fetch-reach", costly=True).total_steps == 300_000
        assert algos.loop_config(name, "car").total_steps == 1_000_000
    for name in ("ppo", "lppo", "sppo"):
        tc = algos.loop_config(name, "ant-safe", costly=True)
        assert (tc.num_envs, tc.unroll_length) == (32, 64)
        assert algos.loop_config(name, "point-circle") == OnPolicyConfig()
    for name in ("cpo", "lcpo"):  # the code's 10 000 env steps per iteration, on any env
        for costly in (False, True):
            tc = algos.loop_config(name, "ant-safe", costly=costly)
            assert (tc.num_envs, tc.unroll_length) == (10, 1000)
    # the agents' minibatch count (Table 5-1) still divides the 2048-transition rollout
    assert 2048 % ppo.default_config("halfcheetah-safe").num_minibatches == 0
    tc = algos.loop_config("lsac", "ant-safe", costly=True)
    assert dataclasses.replace(tc, num_envs=1).num_envs == 1


@pytest.mark.parametrize(
    "algo,env", [("ppo", "pong"), ("lppo", "pong-safe"), ("sppo", "pong-safe")]
)
def test_the_command_line_gives_pixel_envs_the_atari_loop(algo, env):
    tc = cli.default_configs(algo, algos.module(algo), env)["train"]
    assert (tc.num_envs, tc.unroll_length, tc.total_steps) == (8, 128, 20_000_000)
    assert (tc.eval_every, tc.eval_episodes) == (409_600, 8)
    # classic envs keep the single env
    assert cli.default_configs(algo, algos.module(algo), "cartpole-safe")["train"].num_envs == 1


def test_the_atari_loop_gives_way_to_explicit_fields():
    tc = algos.loop_config("ppo", "pong", pixels=True)
    assert tc.steps_per_iteration == 8 * 128
    assert algos.loop_config("cpo", "pong", pixels=True).num_envs == 10  # CPO's own table
