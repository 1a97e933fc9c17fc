"""Classic-control environments of thesis §5-1 (pure jax.numpy ODEs).

Each module exposes ``ENVS: dict[name, factory]``; importing this package registers them.
"""

from envs_jax.registry import register


def _register_all() -> None:
    from envs_jax.classic import car, cartpole, point_circle, quadrotor

    for module in (cartpole, point_circle, car, quadrotor):
        for name, factory in module.ENVS.items():
            register(name, factory)


_register_all()
