"""Synthetic D4RL-style episodes and OT problems for the OTR tests."""

from __future__ import annotations

import numpy as np


def smooth_trajectory(rng: np.random.Generator, steps: int, dim: int) -> np.ndarray:
    """A smooth random curve [steps, dim] (sinusoids plus small noise), float32."""
    t = np.linspace(0.0, 1.0, steps)[:, None]
    freq = rng.uniform(0.5, 2.5, (1, dim))
    phase = rng.uniform(0.0, 2 * np.pi, (1, dim))
    offset = 0.3 * rng.normal(size=(1, dim))
    x = np.sin(2 * np.pi * freq * t + phase) + offset + 0.05 * rng.normal(size=(steps, dim))
    return x.astype(np.float32)


def make_episodes(
    rng: np.random.Generator,
    lengths: list[int],
    dim: int = 6,
    action_dim: int = 3,
    max_steps: int | None = None,
    env_rewards: bool = True,
) -> dict[str, np.ndarray]:
    """Flat arrays in the env package's format, one episode per entry of `lengths`."""
    max_steps = max_steps or max(lengths)
    obs = [smooth_trajectory(rng, n, dim) for n in lengths]
    observations = np.concatenate(obs)
    next_obs = np.concatenate([np.concatenate([o[1:], o[-1:]]) for o in obs])
    terminals = np.zeros(len(observations), bool)
    timeouts = np.zeros(len(observations), bool)
    ends = np.cumsum(lengths) - 1
    for end, n in zip(ends, lengths, strict=True):
        (timeouts if n == max_steps else terminals)[end] = True
    out = {
        "observations": observations,
        "actions": rng.uniform(-1, 1, (len(observations), action_dim)).astype(np.float32),
        "next_observations": next_obs.astype(np.float32),
        "terminals": terminals,
        "timeouts": timeouts,
        "episode_ids": np.repeat(np.arange(len(lengths), dtype=np.int64), lengths),
    }
    if env_rewards:
        out["env_rewards"] = rng.uniform(0, 1, len(observations)).astype(np.float32)
    return out
