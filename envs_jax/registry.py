"""Name -> environment registry: ``make(name, **overrides)`` and ``names()``."""

from __future__ import annotations

import difflib
import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from envs_jax.wrappers import TimeLimit

_REGISTRY: dict[str, Callable[..., Any]] = {}


def register(name: str, factory: Callable[..., Any]) -> None:
    """Register ``factory(**static_kwargs) -> env`` under ``name`` (a built-in name is taken)."""
    _ensure_builtin()
    _add(name, factory)


def _add(name: str, factory: Callable[..., Any]) -> None:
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
        ValueError: unknown name or override (with the closest names), or a bad value:
            not a finite number, another shape than the field's default, outside the
            range the physics allows (the env's ``PARAM_LIMITS``), or a ``max_steps``
            that is not an integer >= 1. The message names the field, the value and
            the allowed range.
    """
    _ensure_builtin()
    if name not in _REGISTRY:
        raise ValueError(
            f"unknown environment {name!r}{_did_you_mean(name, _REGISTRY)}; "
            f"known: {', '.join(sorted(_REGISTRY))}"
        )
    max_steps = overrides.pop("max_steps", None)
    env = _REGISTRY[name]()
    params = env.default_params()
    bad = [k for k in overrides if k not in params._fields]
    if bad:
        raise ValueError(
            f"{name}: unknown override(s) {bad}{_did_you_mean(bad[0], params._fields)}; "
            f"allowed: max_steps, {', '.join(params._fields)}"
        )
    limits = getattr(env, "PARAM_LIMITS", {})
    params = params._replace(
        **{k: _as_leaf(name, k, getattr(params, k), v, limits.get(k)) for k, v in overrides.items()}
    )
    steps = env.max_steps if max_steps is None else _max_steps(name, max_steps)
    return TimeLimit(env, steps), params


def _did_you_mean(word: str, choices) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=2)
    return f" (did you mean {' or '.join(map(repr, close))}?)" if close else ""


def _max_steps(name: str, value: Any) -> int:
    """``max_steps`` as an int in [1, 2^31 - 1]; 2.7 or "200" is refused, not truncated."""
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    ok = ok and math.isfinite(value) and float(value).is_integer() and 1 <= value <= _INT32_MAX
    if not ok:
        raise ValueError(
            f"{name}: max_steps = {value!r} must be an integer in the allowed range "
            f"[1, {_INT32_MAX}]"
        )
    return int(value)


_INT32_MAX = 2**31 - 1


def _as_leaf(name: str, field: str, old: Any, new: Any, limit: tuple | None):
    """``new`` as a leaf like ``old`` (dtype and shape), checked: finite, within ``limit``.

    ``limit`` is ``(lo, hi, lo_open)`` with ``None`` for an open end.
    """
    import jax.numpy as jnp

    where = f"{name}: env parameter {field} = {new!r}"
    old = np.asarray(old)
    try:
        if isinstance(new, str | bytes) or new is None:
            raise TypeError
        value = np.asarray(new, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{where} is not a number (expected shape {old.shape})") from None
    if value.shape != old.shape:
        raise ValueError(
            f"{where} has shape {value.shape}; the field has shape {old.shape} "
            f"(default {np.array2string(old, precision=7, separator=', ')})"
        )
    if not np.isfinite(value).all():
        raise ValueError(f"{where} is not finite (allowed: finite numbers)")
    if np.issubdtype(old.dtype, np.integer) and not (value == np.round(value)).all():
        raise ValueError(f"{where} must be an integer")
    if limit is not None:
        lo, hi, lo_open = limit
        ok = True if lo is None else (value > lo if lo_open else value >= lo).all()
        ok = ok and (True if hi is None else (value <= hi).all())
        if not ok:
            left, lo_s = ("(" if lo_open else "["), ("-inf" if lo is None else f"{lo:g}")
            hi_s = "inf)" if hi is None else f"{hi:g}]"
            raise ValueError(f"{where} is outside the allowed range {left}{lo_s}, {hi_s}")
    return jnp.asarray(value, dtype=old.dtype)


_LOADED = False
_LOCK = threading.Lock()


def _ensure_builtin() -> None:
    """Import the built-in env packages once; thread-safe (a second thread waits)."""
    global _LOADED
    if _LOADED:
        return
    with _LOCK:
        if not _LOADED:
            from envs_jax import classic, mjx, pong

            for package in (classic, mjx, pong):
                for name, factory in package.ENVS.items():
                    _add(name, factory)
            _LOADED = True
