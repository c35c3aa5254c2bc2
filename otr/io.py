"""Reading D4RL-style .npz files and writing labelled outputs atomically."""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from infra.atomic import atomic_open
from otr.validation import InputError

REQUIRED_KEYS = ("observations", "episode_ids")


def load_npz(path: str | os.PathLike, name: str) -> dict[str, np.ndarray]:
    """All arrays of an .npz file (no pickles); InputError if it cannot be read."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{name}: no such file {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{name}: cannot read {path} as .npz ({first})") from exc


def _finite(arr: np.ndarray, label: str) -> None:
    if not np.issubdtype(arr.dtype, np.number):
        raise InputError(f"{label}: expected numbers, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.floating):
        bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
        if bad:
            raise InputError(f"{label}: {bad} non-finite values (NaN or inf)")


def dataset_arrays(
    arrays: Mapping[str, np.ndarray], name: str, use_actions: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Validated (observations [N, D], episode_ids [N], actions [N, A] or None)."""
    keys = REQUIRED_KEYS + (("actions",) if use_actions else ())
    missing = [k for k in keys if k not in arrays]
    if missing:
        raise InputError(f"{name}: missing key(s) {', '.join(repr(k) for k in missing)}")
    obs = np.asarray(arrays["observations"])
    ids = np.asarray(arrays["episode_ids"])
    if obs.ndim != 2:
        raise InputError(f"{name}: 'observations' must be 2-D [N, D], got shape {obs.shape}")
    if obs.shape[0] == 0:
        raise InputError(f"{name}: zero-length dataset (no transitions)")
    if obs.shape[1] == 0:
        raise InputError(f"{name}: 'observations' have dimension 0")
    _finite(obs, f"{name}: 'observations'")
    if ids.shape != (obs.shape[0],):
        raise InputError(f"{name}: 'episode_ids' has shape {ids.shape}, expected "
                         f"({obs.shape[0]},)")
    if not np.issubdtype(ids.dtype, np.integer):
        raise InputError(f"{name}: 'episode_ids' must be integers, got dtype {ids.dtype}")
    actions = None
    if use_actions:
        actions = np.asarray(arrays["actions"])
        if actions.ndim == 1:
            actions = actions[:, None]
        if actions.ndim != 2 or actions.shape[0] != obs.shape[0]:
            raise InputError(f"{name}: 'actions' has shape {actions.shape}, expected "
                             f"({obs.shape[0]}, A)")
        _finite(actions, f"{name}: 'actions'")
    return obs, ids, actions


def sidecar_path(out: str | os.PathLike) -> Path:
    """L.npz -> L.json."""
    return Path(out).with_suffix(".json")


def write_outputs(
    out: str | os.PathLike, arrays: Mapping[str, np.ndarray], sidecar: Mapping[str, Any]
) -> tuple[Path, Path]:
    """Write `arrays` to `out` (.npz) and `sidecar` to its .json, each atomically.

    Both files are written to temporaries in the target directory first; only when both
    are complete are they moved into place (the .npz first).
    """
    out = Path(out)
    meta = sidecar_path(out)
    if not out.parent.is_dir():
        raise InputError(f"output directory {out.parent} does not exist")
    try:
        with atomic_open(meta, "w") as json_file, atomic_open(out, "wb") as npz_file:
            json.dump(sidecar, json_file, indent=2, sort_keys=True, allow_nan=False)
            json_file.write("\n")
            json_file.flush()  # a full disk fails here, before the .npz is moved into place
            os.fsync(json_file.fileno())
            np.savez(npz_file, **arrays)
    except PermissionError as exc:
        raise InputError(f"cannot write {out}: permission denied") from exc
    except OSError as exc:
        raise InputError(f"cannot write {out}: {exc.strerror or exc}") from exc
    return out, meta
