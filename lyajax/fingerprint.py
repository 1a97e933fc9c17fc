"""The fingerprint of a run: everything that shapes its numbers, compared on ``--resume``.

``lyajax train`` records it in ``config.json`` and in every checkpoint: algorithm, env and
every env parameter (after ``--set env.*``), every config field, the seed list, the
evaluation schedule and the versions that change numerics (lyajax, jax, jaxlib, numpy,
the device kind, the matmul precision, x64). A resume rebuilds the run from
``config.json`` and refuses it, naming the first field that differs, if the rebuilt
fingerprint is not the one in the checkpoint; so an edited ``config.json`` (another seed
list, env or value) or an upgraded jax cannot silently continue a run.
"""

from __future__ import annotations

from typing import Any

from lyajax.checkpoints import CheckpointError

_MISSING = "<missing>"


def first_difference(recorded: Any, fresh: Any, path: str = "") -> tuple[str, Any, Any] | None:
    """``(dotted.path, recorded value, fresh value)`` of the first difference, else None."""
    if isinstance(recorded, dict) and isinstance(fresh, dict):
        for key in list(recorded) + [k for k in fresh if k not in recorded]:
            sub = f"{path}.{key}" if path else str(key)
            if key not in recorded or key not in fresh:
                return sub, recorded.get(key, _MISSING), fresh.get(key, _MISSING)
            found = first_difference(recorded[key], fresh[key], sub)
            if found is not None:
                return found
        return None
    if isinstance(recorded, list | tuple) and isinstance(fresh, list | tuple):
        if len(recorded) == len(fresh) and all(
            first_difference(a, b) is None for a, b in zip(recorded, fresh)
        ):
            return None
        return path, list(recorded), list(fresh)
    return None if recorded == fresh else (path, recorded, fresh)


def check_fingerprint(recorded: dict | None, fresh: dict, where: str) -> None:
    """Refuse a resume whose rebuilt run differs from the one that wrote ``where``.

    Raises:
        CheckpointError: the first differing field, its recorded and its current value.
    """
    if recorded is None:
        raise CheckpointError(
            f"{where} holds no run fingerprint (written by an older lyajax); it cannot be "
            "checked against config.json, so it is not resumed: start the run again"
        )
    found = first_difference(recorded, fresh)
    if found is not None:
        field, old, new = found
        raise CheckpointError(
            f"{where} does not match the run rebuilt from config.json: {field} was {old!r} "
            f"when it was written, now it is {new!r} (config.json edited, or other "
            "versions); a run resumes only with the settings and versions it started with"
        )
