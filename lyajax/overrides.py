"""``--set FIELD=VALUE`` overrides: config sections and env parameters.

A field is ``field`` (unique across the config sections), ``section.field`` or
``env.param`` (passed to ``envs_jax.make``). Values are parsed to the type of the field's
default; an unknown field or section gets a "did you mean"; every message names the
section and field.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Sequence
from typing import Any

INT32_MAX = 2**31 - 1  # JAX counts steps in int32


def coerce(default: Any, text: str, where: str) -> Any:
    """Parse ``text`` to the type of ``default`` (bool, int, float, str, tuple, None)."""
    try:
        if isinstance(default, bool):
            low = text.strip().lower()
            if low not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return low in ("true", "1", "yes")
        if isinstance(default, int):
            value = float(text)
            if not value.is_integer():
                raise ValueError
            if abs(value) > INT32_MAX:
                raise OverflowError
            return int(value)
        if isinstance(default, float):
            return float(text)
        if isinstance(default, tuple | list):
            proto = default[0] if len(default) else 0
            parts = [p for p in text.replace("(", "").replace(")", "").split(",") if p.strip()]
            return type(default)(coerce(proto, p.strip(), where) for p in parts)
        if default is None:
            for cast in (int, float):
                try:
                    return cast(text)
                except ValueError:
                    pass
            return None if text.lower() == "none" else text
        return type(default)(text)
    except OverflowError:
        raise ValueError(
            f"{where} = {text} is outside the allowed range [-{INT32_MAX + 1}, {INT32_MAX}] (int32)"
        ) from None
    except (ValueError, TypeError):
        kind = type(default).__name__
        raise ValueError(f"{where}: cannot parse {text!r} as {kind}") from None


def _env_value(text: str) -> Any:
    """An env override: an int, a float, a comma list of floats, else the text itself
    (which ``envs_jax.make`` refuses, naming the field)."""
    parts = [p.strip() for p in text.strip().strip("()[]").split(",")]
    try:
        if len(parts) > 1:
            return [float(p) for p in parts]
        return int(parts[0]) if parts[0].lstrip("+-").isdigit() else float(parts[0])
    except ValueError:
        return text


def config_fields(config: Any) -> dict[str, Any]:
    """``{field: value}`` of a config dataclass or NamedTuple."""
    if dataclasses.is_dataclass(config):
        return {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    return dict(config._asdict())


def replace_fields(config: Any, changes: dict) -> Any:
    """A copy of ``config`` with ``changes`` (a dataclass validates in ``__post_init__``)."""
    if dataclasses.is_dataclass(config):
        return dataclasses.replace(config, **changes)  # __post_init__ validates
    return config.replace_fields(**changes)


def parse_sets(sets: Sequence[str], configs: dict) -> tuple[dict, dict]:
    """Split ``field=value`` strings into per-section config changes and env overrides.

    A field may be written ``field`` (looked up in every config section; must be unique),
    ``section.field`` (e.g. ``train.batch_size``), or ``env.name`` (an env override passed
    to ``envs_jax.make``, e.g. ``env.max_steps=200``).

    Returns:
        ``(changes, env_overrides)`` with ``changes[section][field] = value``.

    Raises:
        ValueError: malformed item, unknown section, unknown or ambiguous field (with a
            "did you mean"), or a value that does not parse as the field's type; the
            message names the section.
    """
    changes: dict[str, dict] = {name: {} for name in configs}
    env_overrides: dict[str, Any] = {}
    for item in sets:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected field=value")
        key, text = (s.strip() for s in item.split("=", 1))
        section, _, field = key.rpartition(".")
        if section == "env":
            env_overrides[field] = _env_value(text)
            continue
        owner = _owner(key, section, field, configs)
        default = config_fields(configs[owner])[field]
        changes[owner][field] = coerce(default, text, f"--set {owner}.{field}")
    return changes, env_overrides


def _owner(key: str, section: str, field: str, configs: dict) -> str:
    """The config section that holds ``field`` (``ValueError`` with a suggestion if none)."""
    if section and section not in configs:
        close = difflib.get_close_matches(section, [*configs, "env"], n=1)
        hint = f"; did you mean {close[0]}.{field}?" if close else ""
        raise ValueError(
            f"--set {key}: unknown section {section!r}; sections: {', '.join(configs)}, env{hint}"
        )
    owners = [
        s for s in configs if (not section or s == section) and field in config_fields(configs[s])
    ]
    if len(owners) > 1:
        raise ValueError(
            f"--set {key}: field {field!r} is in sections {' and '.join(owners)}; write "
            + " or ".join(f"{s}.{field}" for s in owners)
        )
    if owners:
        return owners[0]
    where = [section] if section else list(configs)
    known = [f"{s}.{f}" for s in where for f in config_fields(configs[s])]
    close = difflib.get_close_matches(field, [k.split(".")[1] for k in known], n=3)
    qualified = [k for c in close for k in known if k.endswith(f".{c}")]
    if qualified:
        hint = f"did you mean {' or '.join(dict.fromkeys(qualified))}?"
    else:
        hint = f"known fields: {', '.join(sorted(known))}, env.<param> (env overrides)"
    scope = f"section {section}" if section else f"sections {', '.join(configs)}"
    raise ValueError(f"--set {key}: unknown config field {field!r} in {scope}; {hint}")
