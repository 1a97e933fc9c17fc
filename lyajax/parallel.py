"""Scale past one device with JAX's own sharding: a 1-D mesh, seeds and envs on it.

Everything here is ``jax.jit`` with ``NamedSharding`` in/out shardings over a 1-D
:class:`jax.sharding.Mesh` whose single axis is :data:`AXIS`; XLA's SPMD partitioner does
the rest. There is no ``pmap`` and no hand-written collective. Two layouts:

- **Seed axis** (:func:`shard_seeds`, both trainers): ``jax.vmap(fn)`` over ``[S]`` seeds
  with every input and output leaf split along its leading (seed) axis, so each device runs
  ``S / D`` independent seeds and the devices never talk. Outputs are global arrays with the
  same shapes and (up to float reduction order) the same numbers as the one-device
  ``jax.jit(jax.vmap(fn))``; :func:`gather` turns them into host numpy on any host count.
- **Env axis** (:func:`shard_envs`, on-policy trainer): one learner (optionally vmapped over
  seeds) whose ``N`` training envs are split over the devices. The leaves of the carry that
  carry the env axis (``OnPolicyCarry.env_state``, ``episode_return``,
  ``episode_safety_cost``) are placed ``P(AXIS)`` on that axis; the agent state, keys and
  counters are replicated. Rollouts then come out env-sharded, and because every PPO-family
  loss is a mean over the (minibatch of the) flattened ``[T*N]`` batch, XLA inserts the
  cross-device all-reduce of the gradient itself: gradients are averaged across env
  shards with no change to the agent (``tests/test_parallel.py`` checks the update equals
  the unsharded one and that the compiled program contains an all-reduce).

Seed counts that do not divide the device count (choice, documented here and in
``docs/parallel.md``): by default (``pad=True``) the seed axis is padded EXPLICITLY with
copies of the last seed, a :class:`SeedPaddingWarning` names the padded positions, the
padded results are dropped before returning, so callers always get exactly ``[S]``.
``pad=False`` raises ``ValueError`` instead. Env counts are never padded (extra envs
would change the learning problem): a non-divisible ``num_envs`` is a ``ValueError``.

What the CLI calls for ``--devices N|all``::

    mesh = parallel.make_mesh(parallel.parse_devices(args.devices))
    init = parallel.shard_seeds(trainer.init, mesh)              # keys [S] -> carry [S]
    run = parallel.shard_seeds(lambda c: trainer.run(c, chunk_evals), mesh)
    compile_s = run.compile(jax.eval_shape(jax.vmap(trainer.init), keys))
    carry = init(keys); carry, metrics = run(carry); metrics = parallel.gather(metrics)
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

AXIS = "devices"
# Fields of lyajax.train.on_policy.OnPolicyCarry whose leading (per-seed) axis is the env axis.
ENV_FIELDS = ("env_state", "episode_return", "episode_safety_cost")


class SeedPaddingWarning(UserWarning):
    """The seed axis was padded with duplicate seeds whose results are dropped."""


def parse_devices(value: int | str | None) -> int | None:
    """The ``--devices`` argument: a positive int, ``"all"`` or ``None`` (= all).

    Returns:
        the device count, or ``None`` for all devices.

    Raises:
        ValueError: naming the value and what is allowed.
    """
    if value is None or (isinstance(value, str) and value.strip().lower() == "all"):
        return None
    if isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            raise ValueError(
                f"devices = {value!r} is not a device count; allowed: a positive int or 'all'"
            ) from None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"devices = {value!r}; allowed: a positive int or 'all'")
    return int(value)


def make_mesh(devices: int | str | Sequence[Any] | None = None) -> Mesh:
    """A 1-D mesh (axis :data:`AXIS`) over the first ``devices`` of ``jax.devices()``.

    Args:
        devices: a count, ``"all"``/``None`` (every device, across all processes in a
            ``jax.distributed`` job), or an explicit sequence of ``jax.Device``.

    Raises:
        ValueError: more devices than exist (the message names both counts and the
            platform), a count below 1, or a partial count in a multi-process job (each
            process must own part of the mesh, so only ``"all"`` is allowed there).
    """
    if devices is not None and not isinstance(devices, (str, int, np.integer)):
        chosen = list(devices)
        if not chosen:
            raise ValueError("devices = []: allowed: a non-empty sequence of jax devices")
        return Mesh(np.array(chosen), (AXIS,))
    available = jax.devices()
    count = parse_devices(devices)
    if count is None:
        count = len(available)
    if count > len(available):
        raise ValueError(
            f"devices = {count} but only {len(available)} {available[0].platform} device(s) "
            f"exist; allowed: 1..{len(available)} or 'all' (for virtual CPU devices set "
            "XLA_FLAGS=--xla_force_host_platform_device_count=N before importing jax)"
        )
    if jax.process_count() > 1 and count != len(available):
        raise ValueError(
            f"devices = {count} in a {jax.process_count()}-process run; allowed: 'all' "
            f"({len(available)}): every process must hold a part of the mesh"
        )
    return Mesh(np.array(available[:count]), (AXIS,))


def seed_sharding(mesh: Mesh) -> NamedSharding:
    """Leading (seed) axis split over the mesh, other axes whole."""
    return NamedSharding(mesh, P(AXIS))


def replicated(mesh: Mesh) -> NamedSharding:
    """Every device holds the whole array."""
    return NamedSharding(mesh, P())


def padded_size(num_seeds: int, num_devices: int) -> int:
    """Smallest multiple of ``num_devices`` that is >= ``num_seeds``."""
    return -(-num_seeds // num_devices) * num_devices


def _leading_size(args: tuple) -> int:
    sizes = {int(x.shape[0]) for x in jax.tree.leaves(args) if getattr(x, "ndim", 0) >= 1}
    if not sizes:
        raise ValueError("shard_seeds: the arguments have no array with a leading seed axis")
    if len(sizes) > 1:
        raise ValueError(f"shard_seeds: leading (seed) axes differ: {sorted(sizes)}")
    size = sizes.pop()
    if size < 1:
        raise ValueError("shard_seeds: num_seeds = 0; allowed: >= 1")
    return size


def _pad_rows(x: Any, extra: int) -> Any:
    """Append ``extra`` copies of the last row (arrays or ShapeDtypeStructs)."""
    if isinstance(x, jax.ShapeDtypeStruct):
        return jax.ShapeDtypeStruct((x.shape[0] + extra,) + x.shape[1:], x.dtype)
    return jnp.concatenate([x, jnp.repeat(x[-1:], extra, axis=0)], axis=0)


class SeedSharded:
    """``jax.jit(jax.vmap(fn))`` with the seed axis split over ``mesh`` (see module doc).

    Call it with positional pytrees that all have the same leading ``[S]`` axis (keys,
    carries, ``Hparams`` batches). Returns ``fn``'s outputs with a leading ``[S]`` axis.
    """

    def __init__(self, fn: Callable, mesh: Mesh, *, pad: bool = True):
        self.mesh, self.pad = mesh, pad
        self.num_devices = int(mesh.devices.size)
        self.sharding = seed_sharding(mesh)
        self._jit = jax.jit(jax.vmap(fn), in_shardings=self.sharding, out_shardings=self.sharding)
        self._compiled: dict = {}
        self._warned = False

    def _plan(self, args: tuple) -> tuple[int, int]:
        """``(num_seeds, padded)``; raises or warns (once) when padding is needed."""
        size = _leading_size(args)
        total = padded_size(size, self.num_devices)
        if total == size:
            return size, size
        if not self.pad:
            below = total - self.num_devices
            hint = f"{below} or {total}" if below else f"{total}"
            raise ValueError(
                f"num_seeds = {size} is not divisible by the {self.num_devices} devices of "
                f"the mesh; allowed: a multiple of {self.num_devices} (e.g. {hint}), "
                "or pad=True"
            )
        if not self._warned:
            warnings.warn(
                f"lyajax.parallel: {size} seeds over {self.num_devices} devices; padding the "
                f"seed axis with {total - size} copy(ies) of seed index {size - 1} at positions "
                f"{list(range(size, total))}; their results are dropped",
                SeedPaddingWarning,
                stacklevel=3,
            )
            self._warned = True
        return size, total

    def compile(self, *args: Any) -> float:
        """Ahead-of-time compile for ``args`` (arrays or ``jax.ShapeDtypeStruct``s).

        Later calls with the same shapes reuse the executable. Returns compile seconds.
        """
        size, total = self._plan(args)
        if total != size:
            args = jax.tree.map(lambda x: _pad_rows(x, total - size), args)
        spec = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), args)
        cache_key = jax.tree.structure(spec), tuple(jax.tree.leaves(spec))
        t0 = time.perf_counter()
        self._compiled[cache_key] = self._jit.lower(*spec).compile()
        return time.perf_counter() - t0

    def __call__(self, *args: Any) -> Any:
        size, total = self._plan(args)
        if total != size:
            args = jax.tree.map(lambda x: _pad_rows(x, total - size), args)
        args = place(args, self.sharding)
        spec = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), args)
        cache_key = jax.tree.structure(spec), tuple(jax.tree.leaves(spec))
        out = self._compiled.get(cache_key, self._jit)(*args)
        if total != size:
            out = jax.tree.map(lambda x: x[:size], out)
        return out


def shard_seeds(fn: Callable, mesh: Mesh, *, pad: bool = True) -> SeedSharded:
    """Seed-parallel ``jax.jit(jax.vmap(fn))`` over ``mesh`` (a :class:`SeedSharded`).

    Args:
        fn: a per-seed function of positional args, e.g. ``trainer.train``,
            ``trainer.init`` or ``lambda carry: trainer.run(carry, chunk_evals)``.
        mesh: from :func:`make_mesh`.
        pad: pad a seed count that the device count does not divide (warning naming the
            padded positions; results dropped) instead of raising ``ValueError``.
    """
    return SeedSharded(fn, mesh, pad=pad)


def _is_carry(x: Any) -> bool:
    return all(hasattr(x, f) for f in ENV_FIELDS) and hasattr(x, "_fields")


def env_shardings(tree: Any, mesh: Mesh, *, seed_axis: bool = False) -> Any:
    """Shardings for a pytree holding on-policy carries (env axis split, rest replicated).

    Args:
        tree: any pytree (arrays or ShapeDtypeStructs); every ``OnPolicyCarry`` in it gets
            its :data:`ENV_FIELDS` leaves split along the env axis (axis 0, or axis 1 when
            ``seed_axis``: leaves ``[S, N, ...]``); all other leaves are replicated.
        seed_axis: the tree has a leading vmapped seed axis.

    Raises:
        ValueError: ``num_envs`` not divisible by the device count.
    """
    dim, d = int(seed_axis), int(mesh.devices.size)
    split = NamedSharding(mesh, P(*([None] * dim + [AXIS])))
    rep = replicated(mesh)

    def carry_sharding(x):
        if not _is_carry(x):
            return rep
        for f in ENV_FIELDS:
            for leaf in jax.tree.leaves(getattr(x, f)):
                if leaf.shape[dim] % d:
                    raise ValueError(
                        f"num_envs = {leaf.shape[dim]} is not divisible by the {d} devices "
                        f"of the mesh; allowed: a multiple of {d} (env counts are never padded)"
                    )
        return x._replace(
            **{f: jax.tree.map(lambda _: split, getattr(x, f)) for f in ENV_FIELDS},
            **{
                f: jax.tree.map(lambda _: rep, getattr(x, f))
                for f in x._fields
                if f not in ENV_FIELDS
            },
        )

    return jax.tree.map(carry_sharding, tree, is_leaf=_is_carry)


class EnvSharded:
    """``jax.jit(fn)`` (or of ``jax.vmap(fn)``) with on-policy carries env-sharded."""

    def __init__(self, fn: Callable, mesh: Mesh, *, vmap_seeds: bool = False):
        self.mesh, self.seed_axis = mesh, vmap_seeds
        self.fn = jax.vmap(fn) if vmap_seeds else fn
        self._jits: dict = {}

    @staticmethod
    def _key(args: tuple):
        spec = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), args)
        return jax.tree.structure(spec), tuple(jax.tree.leaves(spec))

    def _jitted(self, args: tuple):
        spec = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), args)
        cache_key = self._key(args)
        if cache_key not in self._jits:
            out = jax.eval_shape(self.fn, *spec)
            kw = dict(seed_axis=self.seed_axis)
            in_sh = env_shardings(spec, self.mesh, **kw)
            out_sh = env_shardings(out, self.mesh, **kw)
            self._jits[cache_key] = (
                jax.jit(self.fn, in_shardings=in_sh, out_shardings=out_sh),
                in_sh,
                None,
            )
        return self._jits[cache_key]

    def compile(self, *args: Any):
        """Compile ahead of time for ``args`` (arrays or ShapeDtypeStructs); later calls
        with the same shapes reuse it. Returns the ``jax.stages.Compiled`` (``as_text()``
        shows the collectives XLA inserted)."""
        jitted, in_sh, _ = self._jitted(args)
        compiled = jitted.lower(*args).compile()
        self._jits[self._key(args)] = (jitted, in_sh, compiled)
        return compiled

    def __call__(self, *args: Any) -> Any:
        jitted, in_sh, compiled = self._jitted(args)
        return (compiled or jitted)(*place(args, in_sh))


def shard_envs(fn: Callable, mesh: Mesh, *, vmap_seeds: bool = False) -> EnvSharded:
    """Env-parallel jit of an on-policy trainer function over ``mesh`` (an :class:`EnvSharded`).

    Args:
        fn: ``trainer.init``, ``trainer.train`` or ``lambda c: trainer.run(c, k)`` of
            :func:`lyajax.train.on_policy.make_train`; every ``OnPolicyCarry`` among its
            inputs and outputs is env-sharded (:func:`env_shardings`).
        vmap_seeds: also ``jax.vmap`` over a leading seed axis (kept whole on every
            device; the env axis is split).
    """
    return EnvSharded(fn, mesh, vmap_seeds=vmap_seeds)


def rollout_shardings(rollout: Any, mesh: Mesh) -> Any:
    """Shardings of a ``lyajax.types.Rollout``: ``[T, N, ...]`` and ``[N, ...]`` env-split.

    Raises:
        ValueError: ``N`` not divisible by the device count.
    """
    d = int(mesh.devices.size)
    n = int(rollout.last_obs.shape[0])
    if n % d:
        raise ValueError(
            f"num_envs = {n} is not divisible by the {d} devices of the mesh; "
            f"allowed: a multiple of {d}"
        )
    time_env = NamedSharding(mesh, P(None, AXIS))
    return rollout._replace(
        transitions=jax.tree.map(lambda _: time_env, rollout.transitions),
        extras=jax.tree.map(lambda _: time_env, rollout.extras),
        last_obs=NamedSharding(mesh, P(AXIS)),
        episode_safety_cost=replicated(mesh),
        episodes_ended=replicated(mesh),
    )


def place(tree: Any, shardings: Any) -> Any:
    """Put host/local values onto (possibly multi-host) shardings.

    One process: ``jax.device_put``. Several: every process passes the SAME global value
    (e.g. keys split from the same seed) and each builds only its addressable shards with
    ``jax.make_array_from_callback`` (typed PRNG keys go through their ``key_data``).
    Arrays that are already global (not fully addressable) are passed through. The
    multi-process branch is written from the JAX docs and not run here (docs/parallel.md).
    """
    if jax.process_count() == 1:
        return jax.device_put(tree, shardings)
    if isinstance(shardings, jax.sharding.Sharding):
        return jax.tree.map(lambda x: _place_global(x, shardings), tree)
    return jax.tree.map(_place_global, tree, shardings)


def _place_global(x: Any, sharding: NamedSharding) -> Any:
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
        return x
    if isinstance(x, jax.Array) and jnp.issubdtype(x.dtype, jax.dtypes.prng_key):
        data = _place_global(np.asarray(jax.random.key_data(x)), sharding)
        return jax.random.wrap_key_data(data, impl=jax.random.key_impl(x))
    host = np.asarray(x)
    return jax.make_array_from_callback(host.shape, sharding, lambda index: host[index])


def gather(tree: Any) -> Any:
    """Host numpy copies of (possibly sharded, possibly multi-host) arrays.

    One process: ``jax.device_get``. Several (``jax.distributed``): every process gets the
    whole array through ``multihost_utils.process_allgather`` (a collective: call it on all
    processes).
    """
    if jax.process_count() == 1:
        return jax.device_get(tree)
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)
