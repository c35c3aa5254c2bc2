"""Loading an offline `.npz` data set and turning it into training arrays."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

REQUIRED = ("observations", "actions", "next_observations", "terminals", "timeouts",
            "episode_ids")
REWARD_FIELD = {"iql": "rewards", "true-reward": "env_rewards", "bc": None}


@dataclass(frozen=True)
class OfflineData:
    """Host-side training arrays (float32), rewards already rescaled."""

    observations: np.ndarray  # [N, D]
    actions: np.ndarray  # [N, A]
    rewards: np.ndarray  # [N]
    masks: np.ndarray  # [N], 1 - terminal; time-outs keep bootstrapping
    next_observations: np.ndarray  # [N, D]
    reward_scale: float  # factor applied to the raw rewards

    @property
    def obs_dim(self) -> int:
        return self.observations.shape[1]

    @property
    def act_dim(self) -> int:
        return self.actions.shape[1]

    def __len__(self) -> int:
        return self.rewards.shape[0]


def trajectory_returns(rewards: np.ndarray, episode_ids: np.ndarray) -> np.ndarray:
    """Undiscounted return of every trajectory (one entry per distinct episode id)."""
    _, inverse = np.unique(episode_ids, return_inverse=True)
    return np.bincount(inverse.ravel(), weights=rewards.astype(np.float64))


def return_range_scale(rewards: np.ndarray, episode_ids: np.ndarray, target: float) -> float:
    """target / (max - min trajectory return), as the official IQL / OTR locomotion setting."""
    rets = trajectory_returns(rewards, episode_ids)
    spread = float(rets.max() - rets.min())
    if not np.isfinite(spread) or spread <= 0.0:
        raise ValueError("all trajectory returns are equal; cannot rescale rewards")
    return target / spread


def load_npz(path: str | os.PathLike, variant: str) -> dict[str, np.ndarray]:
    """Read and validate the arrays a variant needs; raises ValueError with a one-line reason."""
    if not os.path.isfile(path):
        raise ValueError(f"dataset not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except Exception as exc:  # corrupt or not an npz
        raise ValueError(f"cannot read dataset {path}: {exc}") from None
    need = list(REQUIRED)
    field = REWARD_FIELD[variant]
    if field is not None:
        need.append(field)
    missing = [k for k in need if k not in arrays]
    if missing:
        raise ValueError(f"dataset {path} lacks field(s) {missing} needed by variant {variant!r}")
    n = arrays["observations"].shape[0]
    if n == 0:
        raise ValueError(f"dataset {path} is empty")
    for k in need:
        if arrays[k].shape[0] != n:
            raise ValueError(f"field {k!r} has {arrays[k].shape[0]} rows, observations {n}")
    if arrays["observations"].ndim != 2 or arrays["actions"].ndim != 2:
        raise ValueError("observations and actions must be 2-D [N, dim]")
    if arrays["next_observations"].shape != arrays["observations"].shape:
        raise ValueError("next_observations must have the shape of observations")
    for k in ("terminals", "timeouts", "episode_ids") + ((field,) if field else ()):
        if arrays[k].ndim != 1:
            raise ValueError(f"field {k!r} must be 1-D [N]")
    for k in ("observations", "actions", "next_observations") + ((field,) if field else ()):
        if not np.all(np.isfinite(arrays[k])):
            raise ValueError(f"field {k!r} contains non-finite values")
    return {k: arrays[k] for k in need}


def prepare(arrays: dict[str, np.ndarray], variant: str, reward_scale: float) -> OfflineData:
    """Training arrays: rescaled rewards of the variant's field (zeros for bc), masks from
    terminals only, actions clipped to [-1, 1]."""
    field = REWARD_FIELD[variant]
    n = arrays["observations"].shape[0]
    if field is None:
        rewards, scale = np.zeros(n, np.float32), 0.0
    else:
        raw = arrays[field].astype(np.float32)
        scale = return_range_scale(raw, arrays["episode_ids"], reward_scale)
        rewards = (raw * np.float32(scale)).astype(np.float32)
    return OfflineData(
        observations=arrays["observations"].astype(np.float32),
        actions=np.clip(arrays["actions"].astype(np.float32), -1.0, 1.0),
        rewards=rewards,
        masks=1.0 - arrays["terminals"].astype(np.float32),
        next_observations=arrays["next_observations"].astype(np.float32),
        reward_scale=float(scale),
    )


def load_dataset(path: str | os.PathLike, variant: str, reward_scale: float) -> OfflineData:
    """`load_npz` then `prepare`."""
    return prepare(load_npz(path, variant), variant, reward_scale)
