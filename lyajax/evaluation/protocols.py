"""Perturbation protocols of the robustness evaluations, as arrays.

A protocol value (one force, one period, one parameter value) is a :class:`Condition`:
a :class:`Disturbance` (what is added to the env's ``params.disturbance`` at each step)
and a set of env-parameter overrides. Conditions are stacked along a leading axis, so
one compiled program evaluates all of them (:func:`lyajax.evaluation.episodes.evaluate_grid`).

The protocols and where they come from (docs/evaluation.md has the details):

- **Impulse** (thesis §5-1-9, Table 5-4; the thesis-era code): one impulse of magnitude
  F for ONE step, the step that starts at ``t == impulse_at`` (thesis: step 100 of 250;
  LAC paper code: step 200, F = 80..150). Its direction is the env's
  ``disturbance_direction(state, action)``: sign(x) for CartPole (it pushes the cart
  further from the origin; the force enters the cart's equation of motion for that one
  Euler step of tau = 0.02 s), -sign(a) for action-disturbed envs.
- **Constant impulse** (LAC paper code, ``constant_impulse``): the same impulse at every
  step with ``t % every == 0``, t = 0 included (code: every 20 steps).
- **Sinusoid** (LAC paper code, ``various_disturbance``): ``A sin(2 pi t / P + phi)``
  along every component of ``params.disturbance``, with the phase phi ~ U(0, pi) drawn
  per episode (code: A = 80, P = 2..10).
- **Parameter sweep** (LAC paper code, ``param_variation``; thesis "recovery under
  parametric variation"): any float field of the env's ``EnvParams`` (CartPole: pole
  half-length ``length``, ``masscart``, ``masspole``, ...) set to each listed value.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


class Disturbance(NamedTuple):
    """One protocol value (float32 / int32 scalars; stacked: leading axis ``[C]``).

    Attributes:
        impulse: magnitude F of the impulse, in the env's disturbance units (CartPole: N).
        impulse_at: the step index at which a single impulse acts (``t == impulse_at``).
        impulse_every: ``> 0``: the impulse acts at every ``t % impulse_every == 0``
            instead (constant-impulse protocol); 0: once, at ``impulse_at``.
        sin_amplitude: amplitude A of the sinusoidal disturbance (0: none).
        sin_period: its period P in env steps (0: no sinusoid).
    """

    impulse: jax.Array
    impulse_at: jax.Array
    impulse_every: jax.Array
    sin_amplitude: jax.Array
    sin_period: jax.Array


def make_disturbance(
    impulse: float = 0.0,
    impulse_at: int = 0,
    impulse_every: int = 0,
    sin_amplitude: float = 0.0,
    sin_period: float = 0.0,
) -> Disturbance:
    """A :class:`Disturbance` of host numbers (validated: finite, non-negative)."""
    for name, v in (("impulse", impulse), ("sinusoid amplitude", sin_amplitude)):
        if not math.isfinite(v) or v < 0:
            raise ValueError(f"{name} = {v}: must be a finite number >= 0")
    if not math.isfinite(sin_period) or sin_period < 0:
        raise ValueError(f"sinusoid period = {sin_period}: must be a finite number > 0")
    for name, v in (("impulse step", impulse_at), ("impulse period", impulse_every)):
        if int(v) != v or v < 0:
            raise ValueError(f"{name} = {v}: must be an integer >= 0")
    return Disturbance(
        impulse=np.float32(impulse),
        impulse_at=np.int32(impulse_at),
        impulse_every=np.int32(impulse_every),
        sin_amplitude=np.float32(sin_amplitude),
        sin_period=np.float32(sin_period),
    )


def disturbance_at(d: Disturbance, t: jax.Array, direction: jax.Array, phase, like) -> jax.Array:
    """The value of ``params.disturbance`` for the step that starts at ``t``.

    Args:
        d: one (unstacked) disturbance.
        t: ``[]`` int32 step counter of the state being stepped.
        direction: the env's ``disturbance_direction`` for this state and action.
        phase: ``[]`` the episode's sinusoid phase.
        like: the env's default ``params.disturbance`` (its shape and dtype).
    """
    like = jnp.asarray(like, jnp.float32)
    every = jnp.maximum(d.impulse_every, 1)
    on = jnp.where(d.impulse_every > 0, t % every == 0, t == d.impulse_at)
    impulse = on.astype(jnp.float32) * d.impulse * jnp.asarray(direction, jnp.float32)
    angle = 2.0 * jnp.pi * t.astype(jnp.float32) / jnp.maximum(d.sin_period, 1e-6) + phase
    wave = jnp.where(d.sin_period > 0, d.sin_amplitude * jnp.sin(angle), 0.0)
    return jnp.broadcast_to(impulse, like.shape) + wave * jnp.ones_like(like)


@dataclasses.dataclass(frozen=True)
class Condition:
    """One evaluated setting: a label, a disturbance and env-parameter overrides."""

    label: str
    disturbance: Disturbance
    overrides: dict = dataclasses.field(default_factory=dict)
    values: dict = dataclasses.field(default_factory=dict)  # protocol values, for the table


def parse_floats(text: str, what: str) -> list[float]:
    """``"80,85,90"`` -> floats (``ValueError`` naming ``what`` for anything else)."""
    try:
        values = [float(v) for v in str(text).split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{what} = {text!r}: expected comma-separated numbers") from None
    if not values:
        raise ValueError(f"{what} = {text!r}: no values")
    bad = [v for v in values if not math.isfinite(v)]
    if bad:
        raise ValueError(f"{what} = {text!r}: values must be finite, got {bad}")
    return values


def parse_sweep(spec: str, params: Any) -> tuple[str, list[float]]:
    """``"FIELD=v1,v2"`` -> (field, values), checked against the env's ``EnvParams``."""
    if "=" not in spec:
        raise ValueError(f"--sweep-param {spec!r}: expected FIELD=v1,v2,...")
    field, text = (s.strip() for s in spec.split("=", 1))
    fields = list(params._fields)
    if field not in fields:
        raise ValueError(
            f"--sweep-param {field!r}: not a parameter of this env; fields: {', '.join(fields)}"
        )
    if np.asarray(getattr(params, field)).shape != ():
        raise ValueError(f"--sweep-param {field!r}: only scalar parameters can be swept")
    return field, parse_floats(text, f"--sweep-param {field}")


def grid(disturbances: Sequence[tuple[str, dict, Disturbance]], sweeps: Sequence) -> list:
    """The cartesian product of disturbances and parameter sweeps as :class:`Condition`s.

    Args:
        disturbances: ``(label, values, disturbance)`` triples (at least one; use
            ``("none", {}, make_disturbance())`` for the unperturbed env).
        sweeps: ``(field, values)`` pairs; every combination of their values is one
            set of overrides.
    """
    fields = [f for f, _ in sweeps]
    combos = list(itertools.product(*[vals for _, vals in sweeps])) if sweeps else [()]
    out = []
    for (label, values, dist), combo in itertools.product(disturbances, combos):
        over = dict(zip(fields, combo))
        name = " ".join([label] + [f"{f}={v:g}" for f, v in over.items()])
        out.append(Condition(name, dist, over, {**values, **over}))
    return out


def stack_conditions(conditions: Sequence[Condition], params: Any) -> tuple[Disturbance, Any]:
    """``([C] Disturbance, [C] EnvParams)`` of the conditions, for the compiled grid."""
    dist = jax.tree.map(lambda *xs: np.stack(xs), *[c.disturbance for c in conditions])
    per = []
    for c in conditions:
        p = params._replace(
            **{
                k: np.asarray(v, np.asarray(getattr(params, k)).dtype)
                for k, v in c.overrides.items()
            }
        )
        per.append(jax.tree.map(np.asarray, p))
    return dist, jax.tree.map(lambda *xs: np.stack(xs), *per)
