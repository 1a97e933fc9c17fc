"""``TraceOnce``: an env wrapper that makes one traced program trace each env call once.

A training program calls the env's step in its rollout and again in its evaluation (and
the reset in several places); without this every call site re-runs the Python of the
step (for an MJX robot: the whole physics pipeline) while tracing. With ``step`` and
``reset`` under ``jax.jit`` the inner ``jit`` hits JAX's trace cache at the second call
site with the same per-env shapes (``vmap`` batches the cached jaxpr), and XLA inlines it,
so the numbers are unchanged. Measured on the 2-core CPU for PPO on brax's MJX ant (128
envs, ``benchmarks/compile_time.py``): lowering 11.6 s -> 5.7 s, XLA compile 30.6 s ->
29.5 s. Both trainers apply it (:class:`lyajax.train.loop_parts.LoopSpec`); it works on
any object with the env protocol (DESIGN.md §4) and lives here, beside the code that
applies it, so that ``lyajax`` needs nothing from ``envs_jax``.
"""

from __future__ import annotations

from typing import Any

import jax


class TraceOnce:
    """``env`` with ``step`` and ``reset`` jitted; every other attribute is the env's."""

    def __init__(self, env: Any):
        self.env = env
        self._step = jax.jit(env.step)
        self._reset = jax.jit(env.reset)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    @property
    def unwrapped(self) -> Any:
        return getattr(self.env, "unwrapped", self.env)

    def reset(self, key: jax.Array, params: Any):
        return self._reset(key, params)

    def step(self, key: jax.Array, state: Any, action: jax.Array, params: Any):
        return self._step(key, state, action, params)


def trace_once(env: Any) -> Any:
    """``env`` wrapped in :class:`TraceOnce` unless it already is."""
    return env if isinstance(env, TraceOnce) else TraceOnce(env)
