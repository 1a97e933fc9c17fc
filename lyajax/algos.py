"""Algorithm registry: name -> agent module (imported lazily) and its loop defaults.

Every agent module exposes ``FAMILY`` ("off_policy" or "on_policy"), a ``Config``
dataclass, ``default_config(env_name) -> Config`` (thesis tables) and
``make(obs_size, action_size, config) -> Agent``. The settings of the loop that trains it
(``OffPolicyConfig`` / ``OnPolicyConfig``) are :data:`LOOP_DEFAULTS`, built by
:func:`loop_config`.

Loop defaults. Off-policy: the code's k = 100 env steps and m = 50 gradient steps of batch
256 per iteration (notes §1.0); LSAC and LDDPG add the edge buffer D_c of 1e6 transitions,
ready above 256 (notes §1.4; LDDPG takes LSAC's edge rule). Every algorithm trains the
thesis's budget of its env (:mod:`lyajax.thesis_budgets`: 6e5 env steps on CartPole, 1e7 on
HalfCheetah and Quadrotor, ...; §5-1), envs without one the config class's. On-policy:
2048 transitions per update (baselines PPO2, notes §1.6); CPO and LCPO the code's 10 000
env steps per iteration, 10 envs x 1000 steps (notes §1.8). On costly envs (MJX tasks,
``brax:`` envs) the off-policy loop collects with 20 envs and the on-policy loop with 32
envs x 64 steps per seed (:mod:`lyajax.train.defaults`, which says why), unless the table
fixes those fields itself; on pixel envs (``pong``, ``pong-safe``) the on-policy loop is the
original code's Atari loop, 8 envs x 128 steps (:data:`lyajax.train.defaults.ATARI_LOOP`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import ModuleType
from typing import Any

from lyajax import thesis_budgets
from lyajax.train import defaults

_MODULES = {
    "lac": "lyajax.agents.lac",
    "sac": "lyajax.agents.sac",
    "lsac": "lyajax.agents.lsac",
    "ssac": "lyajax.agents.ssac",
    "ddpg": "lyajax.agents.ddpg",
    "lddpg": "lyajax.agents.lddpg",
    "ppo": "lyajax.agents.ppo",
    "lppo": "lyajax.agents.lppo",
    "sppo": "lyajax.agents.sppo",
    "cpo": "lyajax.agents.cpo",
    "lcpo": "lyajax.agents.lcpo",
}


_EDGE = {"edge_buffer_size": 1_000_000, "edge_min_size": 256}
_TRUST_REGION = {"num_envs": 10, "unroll_length": 1000}

#: Loop settings per algorithm that differ from the loop config's own defaults (module
#: docstring), applied over the thesis budget of the env.
LOOP_DEFAULTS: dict[str, dict[str, Any]] = {
    "lac": {},
    "sac": {},
    "ddpg": {},
    "lsac": _EDGE,
    "lddpg": _EDGE,
    "ssac": {},
    "ppo": {},
    "lppo": {},
    "sppo": {},
    "cpo": _TRUST_REGION,
    "lcpo": _TRUST_REGION,
}

_LOOPS: dict[str, Callable[..., Any]] = {
    "off_policy": defaults.off_policy_config,
    "on_policy": defaults.on_policy_config,
}


def names() -> list[str]:
    """All algorithm names."""
    return sorted(_MODULES)


def module(name: str) -> ModuleType:
    """The agent module of ``name`` (``ValueError`` listing the known names)."""
    if name not in _MODULES:
        raise ValueError(f"unknown algorithm {name!r}; known: {', '.join(names())}")
    return importlib.import_module(_MODULES[name])


def loop_config(name: str, env_name: str, *, costly: bool = False, pixels: bool = False):
    """The loop config that trains ``name`` on ``env_name`` by default (module docstring).

    ``costly``: the env is an MJX task or a brax env (the caller knows; ``lyajax`` does not
    import ``envs_jax``), which adds parallel envs per seed (:mod:`lyajax.train.defaults`).
    ``pixels``: a pixel env (``pong``, ``pong-safe``): the on-policy loop is the Atari one.
    """
    family = module(name).FAMILY
    steps = thesis_budgets.thesis_steps(env_name)
    fields = {} if steps is None else {"total_steps": steps}
    fields |= LOOP_DEFAULTS[name]
    extra = {"pixels": True} if pixels and family == "on_policy" else {}
    return _LOOPS[family](costly, **extra, **fields)
