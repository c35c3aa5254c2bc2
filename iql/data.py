"""Loading an offline `.npz` data set and turning it into training arrays."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from contract import dataset

REQUIRED = dataset.TRANSITION_KEYS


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


def return_range_scale(rewards: np.ndarray, episode_ids: np.ndarray, target: float) -> float:
    """target / (max - min trajectory return), as the official IQL / OTR locomotion setting."""
    rets = dataset.episode_totals(rewards, episode_ids)
    spread = float(rets.max() - rets.min())
    if not np.isfinite(spread) or spread <= 0.0:
        raise ValueError("all trajectory returns are equal; cannot rescale rewards")
    return target / spread


def reward_field(rewards: str) -> str | None:
    """The dataset field holding reward source `rewards` (None: no rewards); ValueError for
    an unknown source."""
    if rewards not in dataset.REWARD_SOURCES:
        raise ValueError(f"unknown reward source {rewards!r}; expected one of "
                         f"{tuple(dataset.REWARD_SOURCES)}")
    return dataset.REWARD_SOURCES[rewards]


def load_npz(path: str | os.PathLike, rewards: str) -> dict[str, np.ndarray]:
    """The arrays training on reward source `rewards` needs, read and checked by the shared
    dataset schema (contract.dataset); raises ValueError (InputError) with a one-line reason."""
    need = list(REQUIRED)
    field = reward_field(rewards)
    if field is not None:
        need.append(field)
    arrays = dataset.load(path, require=need, name="dataset")
    return {k: arrays[k] for k in need}


def prepare(arrays: dict[str, np.ndarray], rewards: str,
            reward_scale: float | None) -> OfflineData:
    """Training arrays: rewards of source `rewards` rescaled to `reward_scale` (as they are
    for None; zeros for none), masks from terminals only, actions clipped to [-1, 1]."""
    field = reward_field(rewards)
    n = arrays["observations"].shape[0]
    if field is None:
        rewards, scale = np.zeros(n, np.float32), 0.0
    else:
        raw = arrays[field].astype(np.float32)
        scale = (1.0 if reward_scale is None
                 else return_range_scale(raw, arrays["episode_ids"], reward_scale))
        rewards = (raw * np.float32(scale)).astype(np.float32)
    return OfflineData(
        observations=arrays["observations"].astype(np.float32),
        actions=np.clip(arrays["actions"].astype(np.float32), -1.0, 1.0),
        rewards=rewards,
        masks=1.0 - arrays["terminals"].astype(np.float32),
        next_observations=arrays["next_observations"].astype(np.float32),
        reward_scale=float(scale),
    )


def load_dataset(path: str | os.PathLike, rewards: str,
                 reward_scale: float | None) -> OfflineData:
    """`load_npz` then `prepare`."""
    return prepare(load_npz(path, rewards), rewards, reward_scale)
