"""MuJoCo tasks on MJX (thesis §5-1-3, 5-1-4, 5-1-6). Registered lazily: mujoco is
imported only when one of these envs is made.

Names: ``halfcheetah-safe``, ``halfcheetah-safe-fast``, ``halfcheetah-cost`` (half_cheetah.py),
``ant-safe``, ``ant-safe-fast``, ``ant-cost`` (ant.py), ``fetch-reach`` (fetch_reach.py;
needs the ``gymnasium-robotics`` package for its model; ``fetch-reach-fingers`` keeps only the
finger contacts). ``*-fast`` = the cheap solver variant (``envs_jax.mjx.base.SOLVERS``).
Rendering: ``envs_jax.mjx.render``.
"""

_NAMES = {
    "halfcheetah-safe": ("half_cheetah", "HalfCheetah", {"task": "safe"}),
    "halfcheetah-safe-fast": ("half_cheetah", "HalfCheetah", {"task": "safe", "solver": "fast"}),
    "halfcheetah-cost": ("half_cheetah", "HalfCheetah", {"task": "cost"}),
    "ant-safe": ("ant", "Ant", {"task": "safe"}),
    "ant-safe-fast": ("ant", "Ant", {"task": "safe", "solver": "fast"}),
    "ant-cost": ("ant", "Ant", {"task": "cost"}),
    "fetch-reach": ("fetch_reach", "FetchReach", {}),
    "fetch-reach-fingers": ("fetch_reach", "FetchReach", {"contacts": "fingers"}),
}

#: Every MJX name, in the order above (benchmarks iterate over it).
NAMES = tuple(_NAMES)


def _factory(module: str, cls: str, kwargs: dict):
    def make():
        import importlib

        return getattr(importlib.import_module(f"envs_jax.mjx.{module}"), cls)(**kwargs)

    return make


#: name -> factory, registered by :mod:`envs_jax.registry` (mujoco loads on the first make).
ENVS = {name: _factory(module, cls, kwargs) for name, (module, cls, kwargs) in _NAMES.items()}
