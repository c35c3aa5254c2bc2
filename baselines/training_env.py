"""The environment SB3 trains on: ActiveTrack with training episodes disjoint from all others."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from env import ENV_ID
from env.seeds import BLOCK, EVAL_BASE, MAX_SEED
from env.task import TaskConfig

# env.seeds uses [0, 3e6) for expert, unlabeled and evaluation episodes; training starts above.
TRAIN_SEED_BASE = EVAL_BASE + BLOCK * (MAX_SEED + 1)
TRAIN_SEED_END = 2**31 - 1


class TrainingEpisodes(gym.Wrapper):
    """Gives every episode a seed drawn from [TRAIN_SEED_BASE, 2**31 - 1).

    `reset(seed=s)` restarts the stream of episode seeds from `s`, so a run seed fixes every
    training episode; `reset()` continues the stream.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._episodes = np.random.default_rng()
        self.episode_seed = -1

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._episodes = np.random.default_rng(seed)
        self.episode_seed = int(self._episodes.integers(TRAIN_SEED_BASE, TRAIN_SEED_END))
        return self.env.reset(seed=self.episode_seed, options=options)


def make_training_env(task: TaskConfig) -> gym.Env:
    """ActiveTrack-v0 for `task`, time limit at `task.max_steps`, disjoint training seeds."""
    return TrainingEpisodes(gym.make(ENV_ID, task=task, max_episode_steps=task.max_steps))


def make_vec_env(task: TaskConfig) -> DummyVecEnv:
    """One training env as SB3 wraps it (Monitor, then DummyVecEnv)."""
    return DummyVecEnv([lambda: Monitor(make_training_env(task))])
