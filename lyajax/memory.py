"""Memory of a run, known before anything is allocated or compiled.

The trainer carry (agent, optimiser, replay buffer, env states, keys, for every seed) is
the bulk of a run's device memory; ``jax.eval_shape`` of the vmapped init gives its exact
size without allocating it. A chunk holds two carries at once (the one it reads and the
one it returns), so a run whose two carries exceed the device's memory
(``memory_stats()["bytes_limit"]``, where the backend reports it; CPU does not) is refused
with the numbers and what shrinks them. Temporaries of the rollout and evaluation come on
top; XLA reports them only after compiling (``compiled.memory_analysis()``).
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np


class MemoryBudgetError(ValueError):
    """The run's state does not fit the device (the message gives the numbers)."""


def leaf_bytes(template: Any) -> list[tuple[str, int]]:
    """``(pytree path, bytes)`` of every leaf of a ``jax.eval_shape`` result, largest first."""
    out = []
    for path, x in jax.tree_util.tree_flatten_with_path(template)[0]:
        if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
            x = jax.eval_shape(jax.random.key_data, x)
        out.append((jax.tree_util.keystr(path), int(np.prod(x.shape)) * x.dtype.itemsize))
    return sorted(out, key=lambda item: -item[1])


def device_limit() -> int | None:
    """Bytes the first device may allocate, or None where the backend does not say (CPU)."""
    try:
        stats = jax.devices()[0].memory_stats()
    except Exception:  # noqa: BLE001  (backends without the call)
        return None
    return int(stats["bytes_limit"]) if stats and "bytes_limit" in stats else None


def mib(n: float) -> str:
    return f"{n / 2**20:.1f} MiB" if n < 2**30 else f"{n / 2**30:.2f} GiB"


def report(template: Any, num_seeds: int, num_devices: int = 1) -> str:
    """One line on the carry's size; raises :class:`MemoryBudgetError` if it cannot fit.

    Args:
        template: ``jax.eval_shape`` of the vmapped init (leading axis = seeds).
        num_seeds: seeds in the program.
        num_devices: devices the seeds are sharded over (each holds its share).
    """
    leaves = leaf_bytes(template)
    total = sum(b for _, b in leaves)
    largest = ", ".join(f"{p} {mib(b)}" for p, b in leaves[:3])
    line = (
        f"memory: trainer state {mib(total)} for {num_seeds} seed(s) "
        f"({mib(total / max(num_seeds, 1))} per seed); largest: {largest}"
    )
    limit = device_limit()
    if limit is not None and 2 * total / num_devices > limit:
        raise MemoryBudgetError(
            f"{line}; a chunk holds 2 copies, {mib(2 * total / num_devices)} per device, "
            f"but the device can allocate {mib(limit)}. Shrink it with --set "
            "buffer_size=N (the replay buffer), fewer --seeds, or --devices N to shard them"
        )
    return line
