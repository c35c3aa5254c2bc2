"""Atomic checkpoints of a pytree as a flat `.npz` (leaves keyed by their tree paths)."""

from __future__ import annotations

import json
import os
from typing import Any

import jax
import numpy as np

from infra.atomic import atomic_open

_META = "__meta__"


def _flatten(tree: Any) -> dict[str, np.ndarray]:
    leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
    return {jax.tree_util.keystr(p): np.asarray(v) for p, v in leaves}


def atomic_write(path: str | os.PathLike, write) -> None:
    """Call write(file) on a temp file in the target folder, fsync, then os.replace."""
    with atomic_open(path, "wb") as handle:
        write(handle)


def save(path: str | os.PathLike, tree: Any, meta: dict) -> None:
    """Write the pytree's leaves and a JSON `meta` dict atomically."""
    arrays = _flatten(tree)
    arrays[_META] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    atomic_write(path, lambda f: np.savez(f, **arrays))


def read_meta(path: str | os.PathLike) -> dict:
    """The JSON `meta` dict of a checkpoint, without its arrays."""
    with np.load(path, allow_pickle=False) as f:
        return json.loads(f[_META].tobytes().decode())


def load(path: str | os.PathLike, template: Any) -> tuple[Any, dict]:
    """Read a checkpoint into the structure of `template`; leaves must match in path, shape
    and dtype."""
    with np.load(path, allow_pickle=False) as f:
        stored = {k: f[k] for k in f.files}
    meta = json.loads(stored.pop(_META).tobytes().decode())
    paths_leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    leaves = []
    for p, ref in paths_leaves:
        key = jax.tree_util.keystr(p)
        if key not in stored:
            raise ValueError(f"checkpoint {path} lacks {key}")
        arr = stored.pop(key)
        if arr.shape != np.shape(ref) or arr.dtype != np.asarray(ref).dtype:
            raise ValueError(f"checkpoint leaf {key}: {arr.shape} {arr.dtype} does not match "
                             f"{np.shape(ref)} {np.asarray(ref).dtype}")
        leaves.append(arr)
    if stored:
        raise ValueError(f"checkpoint {path} has unexpected leaves {sorted(stored)[:3]}")
    return jax.tree_util.tree_unflatten(treedef, leaves), meta
