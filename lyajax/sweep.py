"""Hyperparameter and env-parameter sweeps as one vmapped program (``lyajax train --sweep``).

``--sweep FIELD=v1,v2,...`` (repeatable) asks for the grid of every combination of the
listed values, each trained over every seed. A field is

- **traced** when it is an agent ``Hparams`` field (learning rates, alpha3, gamma, the
  Lagrange bounds, ...) or an env parameter (``env.<EnvParams field>``): its values are
  data, so all grid points x seeds are ONE ``jax.vmap`` over *members* (point-major:
  member ``p * S + s`` is grid point ``p`` with seed ``seeds[s]``) and ONE compile;
- **static** otherwise (network widths, the Lyapunov kind, loop settings, ``env.max_steps``):
  such a value changes the program, so the grid is split into *groups*, one program per
  combination of the static values (:func:`groups`); the CLI runs the groups one after
  the other into ``RUN_DIR/group-<k>/`` (each an ordinary resumable run of its traced
  points) and merges their ``metrics.csv`` into the parent's.

Each member's hparams come from the agent config with the point's values applied
(``Config.hparams``), its env params from ``envs_jax.make`` with the run's ``--set env.*``
items and the point's; the env params ride in the carry (:class:`SweepCarry`) so that the
loop is built per member inside the vmap. ``metrics.csv`` of a swept run has a ``sweep``
column (the grid point's index) after ``env_steps``; ``config.json`` lists the points.
"""

from __future__ import annotations

import inspect
import itertools
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from lyajax.overrides import parse_sets, replace_fields


class Sweep(NamedTuple):
    """The parsed ``--sweep`` items: ``fields`` in order, ``values[i]`` the texts of field i."""

    fields: tuple
    values: tuple

    def points(self) -> list[tuple]:
        """Every combination, the first field varying slowest: tuples of ``FIELD=VALUE``."""
        lists = [[f"{f}={v}" for v in vs] for f, vs in zip(self.fields, self.values)]
        return list(itertools.product(*lists))

    def labels(self) -> list[str]:
        """One legend label per point, e.g. ``alpha3=0.5 env.constraint_position=2``."""
        return [" ".join(p) for p in self.points()]


def _split_values(text: str) -> list[str]:
    """Split on commas outside parentheses: ``(64,64),(256,256)`` is two values."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += (ch in "([") - (ch in ")]")
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    return [v.strip() for v in out]


def parse_sweep(items: Sequence[str]) -> Sweep:
    """Parse ``FIELD=v1,v2,...`` items (tuple values in parentheses).

    Raises:
        ValueError: no ``=``, an empty value, a repeated value or field (message names it).
    """
    fields, values = [], []
    for item in items:
        field, sep, rest = item.partition("=")
        field = field.strip()
        if not sep or not field:
            raise ValueError(f"--sweep {item!r}: expected FIELD=v1,v2,...")
        vals = _split_values(rest)
        if any(not v for v in vals):
            raise ValueError(f"--sweep {item!r}: empty value in the list")
        if len(set(vals)) != len(vals):
            raise ValueError(f"--sweep {item!r}: a value is listed twice")
        if field in fields:
            raise ValueError(f"--sweep {field}: the field is swept twice; list all values once")
        fields.append(field)
        values.append(tuple(vals))
    return Sweep(tuple(fields), tuple(values))


def classify(sweep: Sweep, configs: dict, env_param_names: Sequence[str], hparam_names) -> dict:
    """``field -> "traced" | "static"`` (module docstring). Unknown fields raise through
    :func:`lyajax.overrides.parse_sets` with its did-you-mean message."""
    kinds = {}
    for field, vals in zip(sweep.fields, sweep.values):
        changes, env_overrides = parse_sets([f"{field}={vals[0]}"], configs)
        if env_overrides:
            (name,) = env_overrides
            kinds[field] = "traced" if name in env_param_names else "static"
            continue
        (section,) = [s for s, c in changes.items() if c]
        (name,) = changes[section]
        traced = section == "agent" and name in hparam_names
        kinds[field] = "traced" if traced else "static"
    return kinds


def groups(sweep: Sweep, kinds: dict) -> list[dict]:
    """The grid split by static values: ``[{"static": (items), "points": [(index, traced
    items)]}]`` in grid order of first appearance; ``index`` is the point's grid index."""
    out: dict[tuple, list] = {}
    for index, point in enumerate(sweep.points()):
        static = tuple(p for p, f in zip(point, sweep.fields) if kinds[f] == "static")
        traced = tuple(p for p, f in zip(point, sweep.fields) if kinds[f] == "traced")
        out.setdefault(static, []).append((index, traced))
    return [{"static": s, "points": pts} for s, pts in out.items()]


class SweepCarry(NamedTuple):
    """A member's loop carry and the env params it trains on (traced, per member)."""

    inner: Any
    env_params: Any

    @property
    def agent(self) -> Any:
        """The agent state of the inner carry (what ``params.npz`` stores)."""
        inner = self.inner
        for name in ("agent", "agent_state"):
            if hasattr(inner, name):
                return getattr(inner, name)
        return inner


class Member(NamedTuple):
    """What one member's ``init`` gets: its PRNG key, agent hparams and env params."""

    key: Any
    hparams: Any
    env_params: Any


class SweptTrainer(NamedTuple):
    """A trainer over members (grid points x seeds); the driver calls ``inputs(seeds)``
    for the vmapped ``init`` argument instead of one key per seed.

    ``member_points(num_seeds)`` gives each member's grid-point index (the ``sweep``
    column) and ``member_seeds(seeds)`` its seed.
    """

    init: Callable
    run: Callable
    train: Callable
    num_evals: int
    steps_per_eval: int
    inputs: Callable
    point_indices: tuple  # grid index of each of this program's points

    def member_points(self, num_seeds: int) -> list[int]:
        return [p for p in self.point_indices for _ in range(num_seeds)]

    def member_seeds(self, seeds: Sequence[int]) -> list[int]:
        return [s for _ in self.point_indices for s in seeds]

    def __call__(self, key):  # pragma: no cover - the driver calls init/run
        raise TypeError("a swept trainer is driven with init(inputs(seeds)) and run")


def hparams_of(config: Any, action_size: int) -> Any:
    """``config.hparams(action_size)`` (or ``config.hparams()`` where it takes none)."""
    if "action_size" in inspect.signature(config.hparams).parameters:
        return config.hparams(action_size)
    return config.hparams()


def make_swept(
    make_train: Callable,
    env: Any,
    agent: Any,
    train_config: Any,
    hparams: Sequence[Any],
    env_params: Sequence[Any],
    point_indices: Sequence[int],
) -> SweptTrainer:
    """One program over ``len(hparams)`` points (``hparams[i]``, ``env_params[i]``) x seeds.

    ``make_train(env, env_params, agent, train_config)`` is called inside the vmapped
    functions with the member's traced env params, so the loop itself is unchanged.
    """
    import jax
    import jax.numpy as jnp

    base = make_train(env, env_params[0], agent, train_config)
    hp = jax.tree.map(lambda *x: jnp.stack(x), *hparams)
    ep = jax.tree.map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *env_params)

    def inputs(seeds: Sequence[int]) -> Member:
        n = len(seeds)
        keys = jax.vmap(jax.random.key)(jnp.asarray(list(seeds), dtype=jnp.uint32))
        tile = lambda x: jnp.repeat(x, n, axis=0)  # noqa: E731  point-major
        keys = jnp.tile(keys, len(point_indices))
        return Member(keys, jax.tree.map(tile, hp), jax.tree.map(tile, ep))

    def init(member: Member) -> SweepCarry:
        tr = make_train(env, member.env_params, agent, train_config)
        return SweepCarry(tr.init(member.key, member.hparams), member.env_params)

    def run(carry: SweepCarry, num_chunks: int):
        tr = make_train(env, carry.env_params, agent, train_config)
        inner, metrics = tr.run(carry.inner, num_chunks)
        return SweepCarry(inner, carry.env_params), metrics

    def train(member: Member):
        return run(init(member), base.num_evals)

    return SweptTrainer(init, run, train, int(base.num_evals), int(base.steps_per_eval),
                        inputs, tuple(point_indices))  # fmt: skip


def point_configs(configs: dict, items: Sequence[str]) -> tuple[dict, dict]:
    """``(configs with the point's agent/train values, the point's env overrides)``."""
    changes, env_overrides = parse_sets(list(items), configs)
    return {s: replace_fields(c, changes[s]) for s, c in configs.items()}, env_overrides


def record(sweep: Sweep, kinds: dict) -> dict:
    """What ``config.json`` stores of the sweep (and its fingerprint)."""
    return {
        "items": [f"{f}={','.join(v)}" for f, v in zip(sweep.fields, sweep.values)],
        "fields": list(sweep.fields),
        "kinds": dict(kinds),
        "points": [list(p) for p in sweep.points()],
        "labels": sweep.labels(),
    }
