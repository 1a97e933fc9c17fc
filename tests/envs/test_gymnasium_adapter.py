"""The gymnasium adapter: ``check_env`` for every registered name, seeding, signals, vector env.

The reference is gymnasium's own ``gymnasium.utils.env_checker.check_env`` (written by the
gymnasium maintainers). MJX envs are marked ``slow``; as in ``test_contract.py``, only one of them
runs by default (an MJX compile takes > 30 s on the CI-class CPU), the others with
``LYAJAX_MJX_CONTRACT=1``.
"""

import warnings

import gymnasium
import numpy as np
import pytest
from env_params import env_params
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import envs_jax
from envs_jax.gymnasium import GymnasiumEnv, GymnasiumVectorEnv


@pytest.mark.parametrize("name", env_params())
def test_check_env_passes(name):
    env = envs_jax.make_gymnasium(name)
    assert isinstance(env, gymnasium.Env)
    assert env.observation_space.dtype == np.float32
    with warnings.catch_warnings():
        # unbounded observation boxes are legitimate here; the checker only warns about them
        warnings.filterwarnings("ignore", message=".*Box observation space (min|max)imum.*")
        check_env(env, skip_render_check=True)
    env.close()


@pytest.fixture(scope="module")
def cost_env():
    return envs_jax.make_gymnasium("quadrotor-cost", max_steps=3)


def test_reset_is_seeded_and_step_returns_python_scalars(cost_env):
    obs, info = cost_env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == (16,)
    assert {"cost", "safety_cost", "violation", "nan_action", "t"} <= set(info)
    obs, reward, terminated, truncated, info = cost_env.step(np.zeros(6, np.float32))
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
    assert reward == pytest.approx(-info["cost"])  # MDP cost task: reward = -cost
    assert info["cost"] >= 0 and info["safety_cost"] == 0.0 and info["t"] == 1.0


def test_truncation_comes_from_the_env_time_limit(cost_env):
    cost_env.reset(seed=0)
    flags = [cost_env.step(np.zeros(6, np.float32))[3] for _ in range(3)]
    assert flags == [False, False, True]


def test_seeded_resets_are_reproducible_and_seeds_differ():
    env = envs_jax.make_gymnasium("cartpole-cost", seed=5)
    first, _ = env.reset()  # the constructor's seed is used by the first reset
    again, _ = env.reset(seed=5)
    other, _ = env.reset(seed=6)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_step_before_reset_and_bad_render_mode_raise():
    env, params = envs_jax.make("cartpole-cost")
    with pytest.raises(RuntimeError, match="before reset"):
        GymnasiumEnv(env, params).step(np.zeros(1, np.float32))
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        GymnasiumEnv(env, params, render_mode="human")
    with pytest.raises(ValueError, match="num_envs must be >= 1"):
        GymnasiumVectorEnv(env, params, 0)


def test_vector_env_matches_single_env_and_autoresets_same_step():
    """quadrotor-cost is deterministic: every copy must follow the single env exactly."""
    num_envs, actions = 3, np.full(6, 0.3, np.float32)
    vec = envs_jax.make_gymnasium("quadrotor-cost", num_envs=num_envs, max_steps=3)
    assert isinstance(vec, gymnasium.vector.VectorEnv)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert vec.observation_space.shape == (num_envs, 16)
    assert vec.action_space.shape == (num_envs, 6)
    single = envs_jax.make_gymnasium("quadrotor-cost", max_steps=3)
    obs0, _ = single.reset(seed=0)
    vobs, vinfo = vec.reset(seed=0)
    np.testing.assert_allclose(vobs, np.broadcast_to(obs0, vobs.shape))
    assert vinfo["cost"].shape == (num_envs,) and vinfo["_cost"].all()
    for t in range(1, 4):
        obs, reward, terminated, truncated, info = single.step(actions)
        vobs, vreward, vterm, vtrunc, vinfo = vec.step(np.tile(actions, (num_envs, 1)))
        assert vreward.dtype == np.float32 and vterm.dtype == np.bool_
        np.testing.assert_allclose(vreward, reward, rtol=1e-6)
        np.testing.assert_allclose(vinfo["cost"], info["cost"], rtol=1e-6)
        assert vterm.tolist() == [terminated] * num_envs
        assert vtrunc.tolist() == [truncated] * num_envs
        # float32: the vmapped and the single program may differ in the last bit
        np.testing.assert_allclose(vinfo["final_obs"], np.broadcast_to(obs, vobs.shape), rtol=1e-6)
        if t < 3:
            np.testing.assert_allclose(vobs, np.broadcast_to(obs, vobs.shape), rtol=1e-6)
            assert not vinfo["_final_obs"].any()
        else:  # truncated at max_steps: the returned obs is already the next episode's first
            assert vtrunc.all() and vinfo["_final_obs"].all()
            np.testing.assert_allclose(vobs, np.broadcast_to(obs0, vobs.shape))
    # the next step continues the new episode from t = 0
    _, _, _, _, vinfo = vec.step(np.tile(actions, (num_envs, 1)))
    assert vinfo["t"].tolist() == [1.0] * num_envs


def test_vector_env_random_actions_stay_in_space():
    vec = envs_jax.make_gymnasium("cartpole-safe", num_envs=8)
    obs, _ = vec.reset(seed=1)
    vec.action_space.seed(1)
    for _ in range(5):
        obs, reward, terminated, truncated, info = vec.step(vec.action_space.sample())
        assert obs in vec.observation_space
        assert reward.shape == (8,) and np.all(info["safety_cost"] >= 0)
