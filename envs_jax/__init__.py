"""envs_jax: the thesis environments as pure-JAX step functions.

>>> import envs_jax
>>> env, params = envs_jax.make("cartpole-cost")
>>> state = env.reset(jax.random.key(0), params)
"""

from envs_jax import xla_cpu

xla_cpu.apply()  # before any computation: XLA reads XLA_FLAGS when it creates its CPU client

from envs_jax.base import Box, Discrete, Env, EnvState  # noqa: E402
from envs_jax.registry import make, names, register  # noqa: E402

__all__ = ["Box", "Discrete", "Env", "EnvState", "make", "make_gymnasium", "names", "register"]


def make_gymnasium(name: str, **kwargs):
    """:func:`envs_jax.gymnasium.make_gymnasium`, imported lazily (only it needs gymnasium)."""
    from envs_jax.gymnasium import make_gymnasium as _make_gymnasium

    return _make_gymnasium(name, **kwargs)
