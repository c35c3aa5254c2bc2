"""The one schema of the offline datasets (.npz), and the one loader that checks it.

A dataset is a D4RL-style set of flat arrays: one row per transition ("step" keys), plus
a few arrays with one row per episode ("episode" keys). Episodes are the contiguous runs
of `episode_ids`, in order of appearance; episode k of the per-episode keys is the k-th
run. `env collect` writes every key but `rewards` and the OTR keys; `otr label` adds
those; `env subset` keeps the keys it is given.

Every consumer (iql.data, otr.io, `env subset`) reads datasets with `load`, which refuses,
with one line naming the file and the problem, a file that is not an .npz archive, a
missing required key, a declared key of the wrong kind (strings, objects, complex numbers),
shape or length, non-finite numbers, flags other than 0/1, episode ids that are not
contiguous runs, and a file whose set (`infra.fileset`) is inconsistent. Keys the schema
does not declare are kept but must hold real numbers or booleans too.
"""

from __future__ import annotations

import os
import zipfile
import zlib
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from infra.cli import InputError
from infra.fileset import check_member

Per = Literal["step", "episode"]
Kind = Literal["real", "flag", "index"]


@dataclass(frozen=True)
class Field:
    """One declared key: rows per step or per episode, kind of values, number of axes."""

    per: Per
    kind: Kind  # real: finite integers or floats; flag: bool or 0/1; index: integers
    ndim: int
    meaning: str
    bounds: tuple[float, float] | None = None  # the closed range of a real field

SCHEMA: dict[str, Field] = {
    "observations": Field("step", "real", 2, "observation s_t [N, obs_dim]"),
    "actions": Field("step", "real", 2, "action a_t in [-1, 1] [N, act_dim]", (-1.0, 1.0)),
    "next_observations": Field("step", "real", 2, "observation s_t+1 [N, obs_dim]"),
    "env_rewards": Field("step", "real", 1, "ground-truth task reward r_t [N]"),
    "rewards": Field("step", "real", 1, "training reward (OTR labels) [N]"),
    "terminals": Field("step", "flag", 1, "episode ended by failure at t (no bootstrap) [N]"),
    "timeouts": Field("step", "flag", 1, "episode cut by the step limit at t [N]"),
    "episode_ids": Field("step", "index", 1, "episode of each step; one contiguous run each"),
    "episode_seeds": Field("episode", "index", 1, "seed of each episode [n_episodes]"),
    "episode_index": Field("episode", "index", 1, "OTR: episode id of each run [n_episodes]"),
    "expert_index": Field("episode", "index", 1, "OTR: winning expert of each episode"),
    "expert_scores": Field("episode", "real", 2, "OTR: summed reward against each expert"),
}
# The rewards an offline learner can train on, by name, and the field of a dataset file that
# holds them: the labels a labeller wrote (OTR or a constant), the environment's true reward
# (stored with every collected dataset), or none (behaviour cloning).
REWARD_SOURCES: dict[str, str | None] = {"labels": "rewards", "true": "env_rewards", "none": None}

STEP_KEYS = tuple(k for k, f in SCHEMA.items() if f.per == "step")
EPISODE_KEYS = tuple(k for k, f in SCHEMA.items() if f.per == "episode")
TRANSITION_KEYS = ("observations", "actions", "next_observations", "terminals", "timeouts",
                   "episode_ids")  # what every transition dataset has (iql's minimum)


class DatasetError(InputError):
    """A dataset file that does not follow the schema (one line, exit status 1)."""


def episode_slices(episode_ids: np.ndarray, name: str = "episode_ids") -> list[slice]:
    """Slices of the contiguous runs of `episode_ids`; each id must form one run."""
    ids = np.asarray(episode_ids)
    if ids.ndim != 1:
        raise DatasetError(f"{name}: expected a 1-D array, got shape {ids.shape}")
    if ids.size == 0:
        raise DatasetError(f"{name}: no transitions (zero-length dataset)")
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], ids.size]
    run_ids = ids[starts]
    if np.unique(run_ids).size != run_ids.size:
        raise DatasetError(f"{name}: episode ids are not contiguous (an id appears in two "
                           "runs)")
    return [slice(int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def episode_totals(values: np.ndarray, episode_ids: np.ndarray) -> np.ndarray:
    """Per-episode sums of a per-step array (float64), in the order the episodes' runs
    appear; the one per-episode-return helper of the project."""
    slices = episode_slices(episode_ids)
    run = np.repeat(np.arange(len(slices)), [s.stop - s.start for s in slices])
    return np.bincount(run, weights=np.asarray(values, dtype=np.float64), minlength=len(slices))


def episode_lengths(episode_ids: np.ndarray) -> np.ndarray:
    """Steps per episode, in the order the episodes' runs appear."""
    return np.array([s.stop - s.start for s in episode_slices(episode_ids)], dtype=np.int64)


def _is_real(dtype: np.dtype) -> bool:
    return bool(np.issubdtype(dtype, np.integer) or np.issubdtype(dtype, np.floating))


def _check_values(key: str, arr: np.ndarray, kind: Kind) -> str | None:
    """The problem with the values of `arr`, or None."""
    dtype = arr.dtype
    if kind == "index":
        if not np.issubdtype(dtype, np.integer):
            return f"{key!r} must hold integers, got dtype {dtype}"
        return None
    if kind == "flag":
        if dtype == np.bool_:
            return None
        if not _is_real(dtype):
            return f"{key!r} must hold booleans or 0/1, got dtype {dtype}"
        bad = int(np.count_nonzero((arr != 0) & (arr != 1)))
        return f"{key!r} must be 0 or 1, got {bad} other value(s)" if bad else None
    if not _is_real(dtype):
        return f"{key!r} must hold real numbers, got dtype {dtype}"
    if np.issubdtype(dtype, np.floating):
        bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
        if bad:
            return f"{key!r} has {bad} non-finite value(s) (NaN or inf)"
    return None


def validate(arrays: Mapping[str, np.ndarray], name: str, require: Collection[str] = (),
             unchecked: Collection[str] = ()) -> list[slice]:
    """Check `arrays` against the schema; returns the episode slices.

    `require`: keys that must be present (`observations` and `episode_ids` always are).
    `unchecked`: keys the caller replaces without reading; they are not checked.
    DatasetError naming `name` and the problem otherwise.
    """
    need = ["observations", "episode_ids", *(k for k in require
                                             if k not in ("observations", "episode_ids"))]
    missing = [k for k in need if k not in arrays]
    if missing:
        raise DatasetError(f"{name} lacks field(s) {missing} (missing keys)")

    def fail(problem: str) -> DatasetError:
        return DatasetError(f"{name}: {problem}")

    obs = np.asarray(arrays["observations"])
    if obs.ndim != 2:
        raise fail(f"'observations' must be 2-D [N, D], got shape {obs.shape}")
    n = obs.shape[0]
    if n == 0:
        raise fail("zero-length dataset (no transitions)")
    if obs.shape[1] == 0:
        raise fail("'observations' have dimension 0")
    ids = np.asarray(arrays["episode_ids"])
    if ids.shape != (n,):
        raise fail(f"'episode_ids' has shape {ids.shape}, expected ({n},) like 'observations'")
    problem = _check_values("episode_ids", ids, "index")
    if problem:
        raise fail(problem)
    try:
        slices = episode_slices(ids)
    except DatasetError as error:
        raise fail(str(error)) from None
    rows = {"step": n, "episode": len(slices)}
    for key, value in arrays.items():
        if key in unchecked or key in ("episode_ids",):
            continue
        arr = np.asarray(value)
        spec = SCHEMA.get(key)
        if spec is None:
            if arr.dtype != np.bool_ and not _is_real(arr.dtype):
                raise fail(f"{key!r} must hold real numbers or booleans, got dtype {arr.dtype}")
            continue
        expected = rows[spec.per]
        if arr.ndim != spec.ndim or arr.shape[0] != expected:
            axes = f"[{expected}]" if spec.ndim == 1 else f"[{expected}, dim]"
            what = "transitions" if spec.per == "step" else "episodes"
            raise fail(f"{key!r} has shape {arr.shape}, expected {axes} ({expected} {what})")
        if spec.ndim == 2 and arr.shape[1] == 0:
            raise fail(f"{key!r} has dimension 0")
        problem = _check_values(key, arr, spec.kind)
        if problem:
            raise fail(problem)
        if spec.bounds is not None:
            low, high = spec.bounds
            outside = int(np.count_nonzero((arr < low) | (arr > high)))
            if outside:
                raise fail(f"{key!r} has {outside} value(s) outside [{low:g}, {high:g}], the "
                           f"schema's range (min {float(arr.min()):.4g}, max "
                           f"{float(arr.max()):.4g})")
    nxt = arrays.get("next_observations")
    if nxt is not None and "next_observations" not in unchecked and nxt.shape != obs.shape:
        raise fail(f"'next_observations' has shape {nxt.shape}, 'observations' {obs.shape}")
    return slices


def read_npz(path: str | os.PathLike, name: str | None = None) -> dict[str, np.ndarray]:
    """Every array of an .npz archive, in file order (no pickles); DatasetError otherwise."""
    path = Path(path)
    label = name or str(path)
    if not path.is_file():
        raise DatasetError(f"{label}: not found (no such file {path})")
    if not zipfile.is_zipfile(path):
        raise DatasetError(f"{label}: cannot read {path}: not an .npz archive (not a zip file)")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as error:
        first = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise DatasetError(f"{label}: cannot read {path} as .npz ({first})") from None


def load(path: str | os.PathLike, require: Collection[str] = (),
         unchecked: Collection[str] = (), name: str | None = None) -> dict[str, np.ndarray]:
    """Read a dataset file, check its file set and its schema; returns all its arrays.

    `name` labels the file in error messages (default: its path).
    """
    path = Path(path)
    label = f"{name} {path}" if name else str(path)
    arrays = read_npz(path, label)
    check_member(path)
    validate(arrays, label, require, unchecked)
    return arrays
