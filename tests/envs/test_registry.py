"""Registry: names, unknown names and overrides give clear errors, overrides take effect."""

import subprocess
import sys

import jax
import numpy as np
import pytest

import envs_jax
from envs_jax.registry import register
from envs_jax.wrappers import TimeLimit


def test_names_are_sorted_and_include_the_classic_envs():
    names = envs_jax.names()
    assert names == sorted(names)
    for name in ("cartpole-cost", "cartpole-safe", "quadrotor-cost", "quadrotor-safe"):
        assert name in names


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(ValueError, match="unknown environment 'no-such-env'") as err:
        envs_jax.make("no-such-env")
    for name in envs_jax.names():
        assert name in str(err.value)


def test_unknown_override_is_rejected_with_the_allowed_fields():
    with pytest.raises(ValueError, match=r"unknown override\(s\) \['wingspan'\]") as err:
        envs_jax.make("quadrotor-safe", wingspan=1.0)
    assert "max_steps" in str(err.value) and "mass" in str(err.value)


def test_overrides_take_effect():
    env, params = envs_jax.make("quadrotor-safe", mass=0.05, max_steps=17)
    assert isinstance(env, TimeLimit) and env.max_steps == 17
    assert params.mass.dtype == np.float32 and float(params.mass) == pytest.approx(0.05)
    default_env, default = envs_jax.make("quadrotor-safe")
    assert default_env.max_steps == 2000 and float(default.mass) == pytest.approx(0.030)
    # the heavier drone needs more thrust: the first step's velocity differs
    key, step = jax.random.key(0), jax.jit(env.step)
    heavy = step(key, env.reset(key, params), np.ones(6, np.float32), params)
    light = step(key, env.reset(key, default), np.ones(6, np.float32), default)
    assert not np.allclose(np.asarray(heavy.obs[3:6]), np.asarray(light.obs[3:6]))


def test_vector_override_keeps_float32():
    _, params = envs_jax.make("quadrotor-cost", disturbance=[0.0, 0.01, 0, 0, 0, 0])
    assert params.disturbance.dtype == np.float32 and params.disturbance.shape == (6,)


def test_duplicate_registration_is_rejected():
    with pytest.raises(ValueError, match="already registered"):
        register("quadrotor-cost", lambda: None)


def test_a_built_in_name_is_refused_before_any_make():
    """In a fresh process (no env made yet) a clash is refused and the built-ins still work."""
    code = (
        "import envs_jax\n"
        "try:\n"
        "    envs_jax.register('cartpole-cost', lambda: None)\n"
        "except ValueError as e:\n"
        "    print('refused:', e)\n"
        "print(type(envs_jax.make('cartpole-cost')[0].unwrapped).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.splitlines()
    assert lines[0] == "refused: environment 'cartpole-cost' is already registered"
    assert lines[1] == "CartPole"
