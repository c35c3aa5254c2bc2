"""Input checks shared by the library and the CLI; each raises a one-line InputError."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from infra.cli import InputError


def check_trajectories(trajs: Sequence[np.ndarray], name: str) -> int:
    """Check a non-empty list of finite [T_i >= 1, D] arrays with one D; return D."""
    if len(trajs) == 0:
        raise InputError(f"{name}: no trajectories")
    dims = set()
    for i, traj in enumerate(trajs):
        if traj.ndim != 2:
            raise InputError(f"{name}[{i}]: expected a 2-D [steps, dim] array, got shape "
                             f"{traj.shape}")
        if traj.shape[0] == 0:
            raise InputError(f"{name}[{i}]: zero-length trajectory")
        if traj.shape[1] == 0:
            raise InputError(f"{name}[{i}]: zero-dimensional atoms")
        bad = int(np.size(traj) - np.count_nonzero(np.isfinite(traj)))
        if bad:
            raise InputError(f"{name}[{i}]: {bad} non-finite values (NaN or inf)")
        dims.add(int(traj.shape[1]))
    if len(dims) != 1:
        raise InputError(f"{name}: trajectories have different dimensions {sorted(dims)}")
    return dims.pop()


def check_same_dim(dim_a: int, dim_b: int, name_a: str, name_b: str) -> None:
    """Atoms of both sides must have the same dimension."""
    if dim_a != dim_b:
        raise InputError(f"atom dimension differs: {name_a} has {dim_a}, {name_b} has {dim_b}")
