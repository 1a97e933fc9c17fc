"""Classic-control environments of thesis §5-1 (pure jax.numpy ODEs).

Each module exposes ``ENVS: dict[name, factory]``; this package's ``ENVS`` joins them, and
:mod:`envs_jax.registry` registers them on first use.
"""

from envs_jax.classic import car, cartpole, point_circle, quadrotor

ENVS = {
    name: factory
    for module in (cartpole, point_circle, car, quadrotor)
    for name, factory in module.ENVS.items()
}
