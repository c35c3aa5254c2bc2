"""A replay dataset: every transition an online learner saw while it trained (D4RL's
medium-replay), next to the scripted expert's demonstrations.

The learner trains from scratch for `steps` env steps with `seed` (its hyper-parameters are the
baseline's defaults); the episodes it completed in that time are the unlabeled part, the
episode cut short by the end of training is dropped. Training episodes draw their seeds from
the training range (baselines.training_env), disjoint from dataset and evaluation episodes.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from baselines.config import RunSettings, default_hyperparameters, to_dict
from baselines.sb3_runs import build_model
from baselines.training_env import TrainingEpisodes, make_training_env
from env.collect import expert_demonstrations, stack_episodes, write_dataset
from env.task import TASK_OPTIONS, TaskConfig

MIN_EPISODES = 2  # fewer complete episodes than this is not a dataset


class TransitionRecorder(gym.Wrapper):
    """Keeps every complete episode that passes through it (the training env's own view:
    actions as the env received them, true rewards, terminal and time-limit flags)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.episodes: list[dict[str, np.ndarray]] = []
        self.seeds: list[int] = []
        self._steps: list[tuple] = []
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        self._obs, info = self.env.reset(**kwargs)
        self._steps = []
        return self._obs, info

    def step(self, action: np.ndarray) -> tuple:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps.append((self._obs, np.asarray(action, np.float32), obs, float(reward),
                            bool(terminated), bool(truncated)))
        self._obs = obs
        if terminated or truncated:
            o, a, n, r, t, c = zip(*self._steps, strict=True)
            self.episodes.append({
                "observations": np.asarray(o, np.float32), "actions": np.asarray(a, np.float32),
                "next_observations": np.asarray(n, np.float32),
                "env_rewards": np.asarray(r, np.float32), "terminals": np.asarray(t, bool),
                "timeouts": np.asarray(c, bool)})
            self.seeds.append(self._episode_seed())
            self._steps = []
        return obs, reward, terminated, truncated, info

    def _episode_seed(self) -> int:
        env = self.env
        while not isinstance(env, TrainingEpisodes):
            env = env.env  # type: ignore[assignment]
        return env.episode_seed


def replay_history(method: str, seed: int, steps: int, task: TaskConfig
                   ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Train `method` for `steps` env steps and return its completed episodes as flat arrays
    (with episode seeds) and a description of how they were made."""
    hp = default_hyperparameters(method)
    run = RunSettings(steps=steps, eval_every=steps, max_episode_steps=task.max_steps,
                    **{name: getattr(task, name) for name in TASK_OPTIONS})
    recorder = TransitionRecorder(make_training_env(task))
    model = build_model(method, hp, run, seed, env=DummyVecEnv([lambda: Monitor(recorder)]))
    model.learn(steps)
    if len(recorder.episodes) < MIN_EPISODES:
        raise ValueError(f"{method} completed {len(recorder.episodes)} episodes in {steps} env "
                         f"steps; a replay dataset needs at least {MIN_EPISODES}")
    flat = stack_episodes(recorder.episodes, np.asarray(recorder.seeds, np.int64))
    info = {"behaviour": {"learner": method, "seed": seed, "env_steps": steps,
                          "hyperparameters": to_dict(hp)},
            "mixture_name": f"{method}-replay-v1"}
    return flat, info


def write_replay_dataset(out_dir: str | Path, method: str, seed: int, steps: int,
                         n_experts: int, task: TaskConfig) -> dict[str, Path]:
    """experts.npz (expert demonstrations of dataset `seed`) and unlabeled.npz (the replay
    history of `method` trained with `seed`), with sidecars, as one file set."""
    start = time.perf_counter()
    experts = expert_demonstrations(seed, n_experts, task)
    unlabeled, info = replay_history(method, seed, steps, task)
    return write_dataset(out_dir, seed, task, experts, unlabeled, info, start)
