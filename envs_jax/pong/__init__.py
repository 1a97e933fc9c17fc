"""Atari 2600 Pong on pixels in pure JAX: ``pong`` and ``pong-safe`` (thesis §5-1-5).

Modules: ``game`` (rules, one emulator frame), ``render`` (grey screen, 84x84 preprocessing,
the paddle locator), ``env`` (the env protocol: frame skip, frame stack, eq. 5-10).
"""

from envs_jax.registry import register


def _register_all() -> None:
    from envs_jax.pong import env

    for name, factory in env.ENVS.items():
        register(name, factory)


_register_all()
