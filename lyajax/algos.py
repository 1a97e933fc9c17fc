"""Algorithm registry: name -> agent module (imported lazily).

Every agent module exposes ``FAMILY`` ("off_policy" or "on_policy"), a ``Config``
dataclass, ``default_config(env_name) -> Config`` (thesis tables) and
``make(obs_size, action_size, config) -> Agent``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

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


def names() -> list[str]:
    """All algorithm names."""
    return sorted(_MODULES)


def module(name: str) -> ModuleType:
    """The agent module of ``name`` (``ValueError`` listing the known names)."""
    if name not in _MODULES:
        raise ValueError(f"unknown algorithm {name!r}; known: {', '.join(names())}")
    return importlib.import_module(_MODULES[name])
