"""The envs as gymnasium citizens: registered ids, ``render_mode="rgb_array"``, pickling.

The reference checks are gymnasium's own (``gymnasium.make`` / ``make_vec`` and
``gymnasium.utils.env_checker.check_env``). MJX ids are checked as registrations only (making
one compiles nothing, but stepping would cost a > 30 s MJX compile).
"""

from __future__ import annotations

import copy
import pickle
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs_jax
from envs_jax.classic import car, cartpole, point_circle, quadrotor
from envs_jax.gymnasium import GymnasiumEnv, GymnasiumVectorEnv, env_id, register_envs

CLASSIC = [name for m in (cartpole, point_circle, car, quadrotor) for name in m.ENVS]


def test_every_env_is_registered_once():
    ids = register_envs()  # a second registration is a no-op, not a duplicate warning
    assert ids == [env_id(n) for n in envs_jax.names()]
    assert set(ids) <= set(gymnasium.registry)
    assert env_id("cartpole-cost") == "lyajax/cartpole-cost-v0"


def test_mjx_id_is_registered_without_building_it():
    spec = gymnasium.spec("lyajax/halfcheetah-safe-v0")
    assert spec.namespace == "lyajax" and spec.name == "halfcheetah-safe" and spec.version == 0
    assert spec.kwargs == {"name": "halfcheetah-safe"}
    assert spec.entry_point == spec.vector_entry_point == "envs_jax.gymnasium:make_gymnasium"
    assert spec.max_episode_steps is None  # the env's own TimeLimit truncates


@pytest.mark.parametrize("name", CLASSIC)
def test_make_each_classic_id(name):
    env = gymnasium.make(f"lyajax/{name}-v0")
    inner, (native, _) = env.unwrapped, envs_jax.make(name)
    assert isinstance(inner, GymnasiumEnv) and env.spec.id == f"lyajax/{name}-v0"
    assert inner.observation_space.shape == (native.obs_size,)
    assert inner.env.max_steps == native.max_steps
    assert inner.metadata["render_modes"] == ["rgb_array"]
    assert inner.metadata["render_fps"] > 0


def test_make_passes_overrides_seed_and_module_prefix():
    env = gymnasium.make("envs_jax.gymnasium:lyajax/car-v0", max_steps=2, seed=4)
    first, _ = env.reset()  # the constructor's seed
    flags = [env.step(np.zeros(1, np.float32))[3] for _ in range(2)]
    assert flags == [False, True]
    np.testing.assert_array_equal(env.reset(seed=4)[0], first)
    with pytest.raises(ValueError, match="unknown override"):
        gymnasium.make("lyajax/car-v0", sped=2.0)


def test_make_vec_builds_our_vector_env():
    vec = gymnasium.make_vec("lyajax/cartpole-safe-v0", num_envs=3)
    assert isinstance(vec, GymnasiumVectorEnv) and vec.num_envs == 3
    obs, info = vec.reset(seed=0)
    assert obs.shape == (3, 4) and info["cost"].shape == (3,)


def test_check_env_with_rendering():
    env = gymnasium.make("lyajax/cartpole-cost-v0", render_mode="rgb_array").unwrapped
    with warnings.catch_warnings():
        # unbounded observation boxes are legitimate here; the checker only warns about them
        warnings.filterwarnings("ignore", message=".*Box observation space (min|max)imum.*")
        check_env(env)  # includes gymnasium's render checks for render_mode="rgb_array"


@pytest.mark.parametrize("name", ["cartpole-cost", "point-circle", "car"])
def test_rgb_array_frames(name):
    env = envs_jax.make_gymnasium(name, render_mode="rgb_array", seed=0)
    assert env.render() is None  # before the first reset
    env.reset()
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.shape[0] >= 100 and first.shape[1] >= 100
    assert first.min() < 128 < first.max()  # something is drawn on the white background
    env.action_space.seed(0)
    for _ in range(3):
        env.step(env.action_space.sample())
    later = env.render()
    assert later.shape == first.shape and not np.array_equal(later, first)


def test_render_mode_none_or_unknown():
    assert envs_jax.make_gymnasium("car").render() is None
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        envs_jax.make_gymnasium("car", render_mode="human")


def test_pickle_and_deepcopy_continue_exactly():
    env = gymnasium.make("lyajax/cartpole-safe-v0", render_mode="rgb_array")
    env.reset(seed=7)
    action = np.array([0.4], np.float32)
    env.step(action)
    env.render()  # the drawing canvas exists now and must not travel
    clone = pickle.loads(pickle.dumps(env))
    twin = copy.deepcopy(env)
    expected = env.step(action)
    for other in (clone, twin):
        got = other.step(action)
        np.testing.assert_array_equal(got[0], expected[0])
        assert got[1:4] == expected[1:4] and got[4] == expected[4]
        assert other.render().shape == env.render().shape
    # the PRNG stream continues too: the next resets without a seed agree
    np.testing.assert_array_equal(env.reset()[0], clone.reset()[0])


def test_vector_env_pickles():
    vec = envs_jax.make_gymnasium("car", num_envs=2)
    vec.reset(seed=3)
    clone = pickle.loads(pickle.dumps(vec))
    actions = np.full((2, 1), 0.3, np.float32)
    np.testing.assert_array_equal(vec.step(actions)[0], clone.step(actions)[0])
