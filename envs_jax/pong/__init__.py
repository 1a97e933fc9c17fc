"""Atari 2600 Pong on pixels in pure JAX: ``pong`` and ``pong-safe`` (thesis §5-1-5).

Modules: ``game`` (rules, one emulator frame), ``render`` (grey screen, 84x84 preprocessing,
the paddle locator), ``env`` (the env protocol: frame skip, frame stack, eq. 5-10).
``ENVS`` (name -> factory) is what :mod:`envs_jax.registry` registers.
"""

from envs_jax.pong.env import ENVS  # noqa: F401  (registered by envs_jax.registry)
