"""Name -> environment registry: ``make(name, **overrides)`` and ``names()``."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from envs_jax.wrappers import TimeLimit

_REGISTRY: dict[str, Callable[..., Any]] = {}


def register(name: str, factory: Callable[..., Any]) -> None:
    """Register ``factory(**static_kwargs) -> env`` under ``name``."""
    if name in _REGISTRY:
        raise ValueError(f"environment {name!r} is already registered")
    _REGISTRY[name] = factory


def names() -> list[str]:
    """All registered environment names, sorted."""
    _ensure_builtin()
    return sorted(_REGISTRY)


def make(name: str, **overrides: Any):
    """Build an environment and its default parameters.

    Args:
        name: a registered name (see :func:`names`).
        **overrides: either fields of the env's ``EnvParams`` (replaced in the
            returned params) or ``max_steps`` (episode length of the ``TimeLimit``).

    Returns:
        ``(env, params)``; the env is wrapped in :class:`TimeLimit`.

    Raises:
        ValueError: unknown name (the message lists the known ones) or unknown
            override (the message lists the allowed fields).
    """
    _ensure_builtin()
    if name not in _REGISTRY:
        raise ValueError(f"unknown environment {name!r}; known: {', '.join(sorted(_REGISTRY))}")
    max_steps = overrides.pop("max_steps", None)
    env = _REGISTRY[name]()
    params = env.default_params()
    bad = [k for k in overrides if k not in params._fields]
    if bad:
        raise ValueError(
            f"{name}: unknown override(s) {bad}; allowed: max_steps, {', '.join(params._fields)}"
        )
    params = params._replace(**{k: _as_leaf(getattr(params, k), v) for k, v in overrides.items()})
    env = TimeLimit(env, int(max_steps) if max_steps is not None else env.max_steps)
    return env, params


def _as_leaf(old, new):
    import jax.numpy as jnp

    return jnp.asarray(new, dtype=jnp.asarray(old).dtype)


_LOADED = False
_LOCK = threading.Lock()


def _ensure_builtin() -> None:
    """Import the built-in env packages once; thread-safe (a second thread waits)."""
    global _LOADED
    if _LOADED:
        return
    with _LOCK:
        if not _LOADED:
            from envs_jax import classic, mjx  # noqa: F401  (register on import; mjx lazily)

            _LOADED = True
