"""Traced (sweepable) hyperparameters, declared once on a config dataclass (DESIGN.md §4).

A config field is either static (it shapes the program: widths, choices, counts) or
traced: a float that the program reads from ``state.hparams`` at run time, so that a
``vmap`` over a batch of ``Hparams`` is a sweep. A traced field is declared with
:func:`traced` and nothing else: :func:`hparams_type` derives the NamedTuple ``Hparams``
of a config class from those marks (in field order) and :meth:`Traced.hparams` fills it
with float32 scalars::

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class Config(Traced):
        hidden: tuple[int, ...] = (64, 64)  # static
        gamma: float = traced(0.99)  # traced: becomes Hparams.gamma

    Hparams = hparams_type(Config)

A subclass that redeclares a field (a new default) keeps the base's mark; :func:`static`
turns a traced base field into a static one (e.g. a field the subclass does not use).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

_MARK = "traced"


def traced(default: Any, **kwargs: Any) -> Any:
    """A traced config field with ``default`` (``dataclasses.field`` keywords pass on)."""
    return dataclasses.field(default=default, metadata={_MARK: True}, **kwargs)


def static(default: Any, **kwargs: Any) -> Any:
    """A static field redeclaring a base class's traced one (it leaves ``Hparams``)."""
    return dataclasses.field(default=default, metadata={_MARK: False}, **kwargs)


def traced_names(config_cls: type) -> tuple[str, ...]:
    """The traced fields of ``config_cls`` in field order.

    A field's mark is the one of its most derived declaration that has one, so a
    redeclaration without :func:`traced` / :func:`static` keeps the base's mark.
    """
    marks: dict[str, bool] = {}
    for cls in reversed(config_cls.__mro__):
        own = cls.__dict__.get("__dataclass_fields__", {})
        for name in cls.__dict__.get("__annotations__", {}):
            if name in own and _MARK in own[name].metadata:
                marks[name] = own[name].metadata[_MARK]
    return tuple(f.name for f in dataclasses.fields(config_cls) if marks.get(f.name, False))


@functools.cache
def hparams_type(config_cls: type) -> type:
    """The ``Hparams`` NamedTuple of ``config_cls``: one ``[]`` float32 field per traced field.

    Cached, so every call for a class returns the same type (``type(hp) is mod.Hparams``).
    """
    names = traced_names(config_cls)
    cls = NamedTuple("Hparams", [(n, jax.Array) for n in names])
    cls.__module__ = config_cls.__module__
    cls.__doc__ = (
        f"Sweepable float32 scalars of :class:`{config_cls.__module__}.{config_cls.__qualname__}`"
        f" (its traced fields: {', '.join(names)})."
    )
    return cls


def owner(config: Any) -> str:
    """The name of a config's class as a user writes it, e.g. ``lac.Config``."""
    cls = type(config)
    return f"{cls.__module__.rsplit('.', 1)[-1]}.{cls.__qualname__}"


def build(config: Any, action_size: int | None = None) -> Any:
    """``hparams_type(type(config))`` filled from ``config`` as float32 scalars.

    A ``target_entropy`` left at ``None`` becomes ``-action_size`` (H_t = -dim(A), the SAC
    default of Haarnoja et al. that Tables 5-2/5-3 refine per env).
    """
    cls = hparams_type(type(config))
    values = []
    for name in cls._fields:
        value = getattr(config, name)
        if name == "target_entropy" and value is None:
            if action_size is None:
                raise ValueError(
                    f"{owner(config)}.hparams: target_entropy is None; pass action_size"
                )
            value = -float(action_size)
        values.append(jnp.asarray(value, jnp.float32))
    return cls(*values)


class Traced:
    """Mixin of the agent configs: :meth:`hparams` from the :func:`traced` fields."""

    def hparams(self, action_size: int | None = None) -> Any:
        """The traced fields as float32 scalars (``target_entropy=None`` -> -action_size)."""
        return build(self, action_size)
