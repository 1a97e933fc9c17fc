"""Validation helpers shared by every config dataclass (DESIGN.md §5).

Configs are frozen keyword-only dataclasses; ``__post_init__`` calls these helpers so
that a bad value fails before anything is compiled, with the field, the value and
the allowed range in the message. ``owner`` names the config class as a user writes it
(``lac.Config``, ``OffPolicyConfig``).
"""

from __future__ import annotations

import math


def check_range(
    owner: str,
    field: str,
    value: float,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> None:
    """Raise ``ValueError`` unless ``lo <= value <= hi`` (open ends if requested).

    Example message: ``lac.Config.alpha3 = 1.5 is outside the allowed range [0, 1)``.
    """
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value < hi if hi_open else value <= hi
    if not ok:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise ValueError(
            f"{owner}.{field} = {value!r} is outside the allowed range {left}{lo_s}, {hi_s}{right}"
        )


def check_positive_int(owner: str, field: str, value: int, minimum: int = 1) -> None:
    """Raise ``ValueError`` unless ``value`` is an int >= ``minimum``."""
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"{owner}.{field} = {value!r} must be an integer >= {minimum}")


def check_choice(owner: str, field: str, value: str, choices: tuple[str, ...]) -> None:
    """Raise ``ValueError`` unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{owner}.{field} = {value!r}; allowed: {', '.join(choices)}")


def check_widths(owner: str, field: str, widths: object) -> None:
    """Raise ``ValueError`` unless ``widths`` is a non-empty tuple (or list) of ints >= 1,
    the hidden-layer widths of an MLP."""
    ok = isinstance(widths, (tuple, list)) and len(widths) > 0
    ok = ok and all(isinstance(h, int) and not isinstance(h, bool) and h >= 1 for h in widths)
    if not ok:
        raise ValueError(f"{owner}.{field} = {widths!r} must be a non-empty tuple of ints >= 1")
