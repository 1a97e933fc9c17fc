"""envs_jax: the thesis environments as pure-JAX step functions.

>>> import envs_jax
>>> env, params = envs_jax.make("cartpole-cost")
>>> state = env.reset(jax.random.key(0), params)
"""

from envs_jax.base import Box, Discrete, Env, EnvState
from envs_jax.registry import make, names, register

__all__ = ["Box", "Discrete", "Env", "EnvState", "make", "make_gymnasium", "names", "register"]


def make_gymnasium(name: str, **kwargs):
    """:func:`envs_jax.gymnasium.make_gymnasium`, imported lazily (only it needs gymnasium)."""
    from envs_jax.gymnasium import make_gymnasium as _make_gymnasium

    return _make_gymnasium(name, **kwargs)
