"""COMPATIBILITY SHIM for brax 0.14.2's trainers on jax >= 0.10 (benchmarks only).

brax 0.14.2's PPO/SAC trainers call ``jax.device_put_replicated``, which jax 0.10 removed
(google/brax#671; reference/platform_notes.md "brax's trainers on current jax"). This
restores a replacement - stack the pytree over the local devices and ``device_put`` it onto
a ``NamedSharding`` along that axis - so brax can run as the PEER of the benchmarks.
Never imported by ``lyajax`` or ``envs_jax``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def device_put_replicated(x, devices):
    """Replacement of the removed ``jax.device_put_replicated``: ``[len(devices), ...]``."""
    mesh = jax.sharding.Mesh(np.asarray(devices), ("replica",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("replica"))
    return jax.tree.map(
        lambda a: jax.device_put(jnp.stack([jnp.asarray(a)] * len(devices)), sharding), x
    )


def install() -> bool:
    """Install the shim if jax lacks the function; returns whether it was installed."""
    if hasattr(jax, "device_put_replicated"):
        return False
    jax.device_put_replicated = device_put_replicated
    return True
