"""Reading datasets through the shared schema (contract.dataset) and writing labelled outputs as
one file set (infra.fileset)."""

from __future__ import annotations

import os
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from contract import dataset
from infra.fileset import npz_writer, sidecar_of, write_set


def load_npz(path: str | os.PathLike, name: str, use_actions: bool = False,
             unchecked: Collection[str] = ()) -> dict[str, np.ndarray]:
    """All arrays of a dataset file, checked against the schema (`actions` required with
    `use_actions`; `unchecked` keys are the ones the caller replaces)."""
    require = ("actions",) if use_actions else ()
    return dataset.load(path, require=require, unchecked=unchecked, name=name)


def dataset_arrays(
    arrays: Mapping[str, np.ndarray], use_actions: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(observations [N, D], episode_ids [N], actions [N, A] or None) of a loaded dataset."""
    actions = np.asarray(arrays["actions"]) if use_actions else None
    return np.asarray(arrays["observations"]), np.asarray(arrays["episode_ids"]), actions


def write_outputs(
    out: str | os.PathLike, arrays: Mapping[str, np.ndarray], sidecar: Mapping[str, Any]
) -> tuple[Path, Path]:
    """Write `arrays` to `out` (.npz) and `sidecar` to its .json as one file set.

    The sidecar records the sha256 of the .npz; nothing is moved into place before both
    files are complete, and readers refuse a pair whose hashes disagree.
    """
    out = Path(out)
    write_set({out: (npz_writer(dict(arrays)), sidecar)})
    return out, sidecar_of(out)
