"""Split flat D4RL-style arrays into episodes and back."""

from __future__ import annotations

import numpy as np

from otr.validation import InputError


def episode_slices(episode_ids: np.ndarray, name: str = "episode_ids") -> list[slice]:
    """Slices of the contiguous runs of `episode_ids`; each id must form one run."""
    ids = np.asarray(episode_ids)
    if ids.ndim != 1:
        raise InputError(f"{name}: expected a 1-D array, got shape {ids.shape}")
    if ids.size == 0:
        raise InputError(f"{name}: no transitions (zero-length dataset)")
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], ids.size]
    run_ids = ids[starts]
    if np.unique(run_ids).size != run_ids.size:
        raise InputError(f"{name}: episode ids are not contiguous (an id appears in two runs)")
    return [slice(int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def split(array: np.ndarray, slices: list[slice]) -> list[np.ndarray]:
    """Per-episode views of a flat array."""
    return [array[s] for s in slices]
