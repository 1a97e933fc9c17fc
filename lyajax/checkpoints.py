"""Checkpoints and final parameters of a run: ``checkpoint.npz`` and ``params.npz``.

A checkpoint holds the whole vmapped trainer carry (PRNG keys as raw key data) and JSON
metadata (tree structure, each leaf's dtype and shape, the run's fingerprint), so that a
checkpoint of another program is refused before anything is compiled. ``params.npz``
holds the final agent state, one array per ``jax.tree_util.keystr`` path; it is read back
into a rebuilt agent's state by :func:`read_params` (``lyajax eval``). Both are written
atomically (:func:`lyajax.runs.atomic_write`).
"""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from lyajax.runs import RunDirError, atomic_write

_META = "__meta__"


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable or does not match the run."""


def _is_key(x: Any) -> bool:
    return jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def _leaf_sig(x: Any) -> str:
    return f"{x.dtype}{list(x.shape)}"


def _treedef_sig(treedef: Any) -> str:
    """The tree structure as text without the memory addresses that some static node data
    prints (MJX's contact fields: ``<... object at 0x7f...>``), which differ per process, so
    that a checkpoint written by one process matches the same program in another."""
    return _ADDRESS.sub("", str(treedef))


_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")


def save_checkpoint(path: str | Path, carry: Any, meta: dict) -> None:
    """Atomically save a pytree carry (PRNG keys as raw key data) plus JSON ``meta``.

    The tree structure and each leaf's dtype/shape are stored so that
    :func:`load_checkpoint` can refuse a checkpoint of a different program.
    """
    leaves, treedef = jax.tree.flatten(carry)
    arrays = {}
    for k, x in enumerate(leaves):
        arrays[f"leaf_{k}"] = np.asarray(jax.random.key_data(x) if _is_key(x) else x)
    full_meta = dict(meta)
    full_meta["treedef"] = _treedef_sig(treedef)
    full_meta["leaves"] = [_leaf_sig(x) for x in leaves]
    full_meta["key_impls"] = {
        k: str(jax.random.key_impl(x)) for k, x in enumerate(leaves) if _is_key(x)
    }
    arrays[_META] = np.frombuffer(json.dumps(full_meta).encode(), dtype=np.uint8)
    atomic_write(path, lambda f: np.savez(f, **arrays))


def read_checkpoint_meta(path: str | Path) -> dict:
    """The JSON metadata of a checkpoint alone (no arrays read): cheap, before compiling.

    Raises:
        CheckpointError: unreadable or not a checkpoint (the message names the file).
    """
    try:
        with np.load(path, allow_pickle=False) as z:  # lazy: reads the metadata member only
            meta = json.loads(bytes(z[_META]).decode())
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as e:
        raise CheckpointError(f"checkpoint {path} is corrupt or unreadable ({e})") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("evals_done"), int):
        raise CheckpointError(f"checkpoint {path} is corrupt or unreadable (bad metadata)")
    return meta


def load_checkpoint(path: str | Path, template: Any) -> tuple[Any, dict]:
    """Load a carry saved by :func:`save_checkpoint`, checked against ``template``.

    Every member's CRC is verified first, then the tree structure and each leaf's
    dtype/shape (all before anything is compiled: ``template`` is only traced).

    Args:
        path: the checkpoint file.
        template: a pytree with the expected structure (e.g. ``jax.eval_shape`` of init).

    Returns:
        ``(carry, meta)``: the carry as device arrays (keys re-wrapped), and the metadata.

    Raises:
        CheckpointError: missing, unreadable/corrupt, or of a different structure; the
            message names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} not found; the run cannot be resumed")
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
        if bad is not None:
            raise ValueError(f"member {bad} fails its CRC check")
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z[_META]).decode())
            arrays = [z[f"leaf_{k}"] for k in range(len(meta["leaves"]))]
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as e:
        raise CheckpointError(f"checkpoint {path} is corrupt or unreadable ({e})") from None
    leaves, treedef = jax.tree.flatten(template)
    expected = [_leaf_sig(x) for x in leaves]
    stored = _ADDRESS.sub("", str(meta.get("treedef")))  # older files kept the addresses
    if stored != _treedef_sig(treedef) or meta.get("leaves") != expected:
        raise CheckpointError(
            f"checkpoint {path} does not match this run's trainer state "
            "(different algorithm, config, seeds or lyajax version)"
        )
    if [_leaf_sig(a) for a in arrays] != _stored_sigs(leaves):
        raise CheckpointError(f"checkpoint {path}: stored arrays do not match its own metadata")
    out = []
    for k, (t, a) in enumerate(zip(leaves, arrays)):
        if _is_key(t):
            out.append(jax.random.wrap_key_data(a, impl=meta["key_impls"][str(k)]))
        else:
            out.append(jax.numpy.asarray(a, dtype=t.dtype))
    return jax.tree.unflatten(treedef, out), meta


def _stored_sigs(leaves: list) -> list[str]:
    """What the arrays of a checkpoint of ``leaves`` look like on disk (keys as raw data)."""
    return [_leaf_sig(jax.eval_shape(jax.random.key_data, x) if _is_key(x) else x) for x in leaves]


def save_params(path: str | Path, tree: Any) -> None:
    """Atomically save a params pytree as ``.npz``, one array per ``jax.tree_util.keystr`` path."""
    arrays = {}
    for p, x in jax.tree_util.tree_flatten_with_path(tree)[0]:
        name = jax.tree_util.keystr(p) or "value"
        arrays[name] = np.asarray(jax.random.key_data(x) if _is_key(x) else x)
    atomic_write(path, lambda f: np.savez(f, **arrays))


def read_params(path: Path, template: Any) -> Any:
    """A params pytree written by :func:`save_params`, checked against ``template``.

    Raises:
        RunDirError: file missing (the run has not finished), unreadable, or with
            missing or differently shaped arrays (the message names the first one).
    """
    if not path.is_file():
        raise RunDirError(
            f"{path} not found: the run has not finished; evaluate its latest checkpoint "
            "with --checkpoint"
        )
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise RunDirError(f"{path} is corrupt or unreadable ({e})") from None
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    out = []
    for p, t in leaves:
        name = jax.tree_util.keystr(p) or "value"
        a = arrays.get(name)
        is_key = _is_key(t)
        ok = a is not None and (
            a.shape[: len(t.shape)] == t.shape
            if is_key
            else (a.shape, a.dtype) == (t.shape, t.dtype)
        )
        if not ok:
            got = "missing" if a is None else f"{a.dtype}{list(a.shape)}"
            raise RunDirError(
                f"{path}: array {name} is {got}, expected {t.dtype}{list(t.shape)} "
                "(written by another algorithm, config or lyajax version?)"
            )
        out.append(jax.random.wrap_key_data(a) if is_key else jnp.asarray(a))
    return jax.tree_util.tree_unflatten(treedef, out)
