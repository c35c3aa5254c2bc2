"""The env SB3 trains on: SB3's checker, disjoint training seeds, timeouts in the buffer."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
from stable_baselines3.common.env_checker import check_env

import env
from baselines.config import RunSettings
from baselines.sb3_runs import build_model
from baselines.training_env import TRAIN_SEED_BASE, make_training_env
from env.seeds import evaluation_seeds
from env.task import TaskConfig


def test_sb3_check_env_passes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env.ENV_ID))
        check_env(make_training_env(TaskConfig(max_steps=30)))


def test_training_episodes_are_seeded_and_disjoint_from_evaluation():
    def episode_seeds(run_seed: int) -> list[int]:
        e = make_training_env(TaskConfig(max_steps=5))
        e.reset(seed=run_seed)
        seeds = [e.episode_seed]
        for _ in range(5):
            e.reset()
            seeds.append(e.episode_seed)
        return seeds

    a = episode_seeds(3)
    assert a == episode_seeds(3) and a != episode_seeds(4)
    assert min(a) >= TRAIN_SEED_BASE > evaluation_seeds(999, 1000).max()


def test_training_env_pickles_mid_episode():
    e = make_training_env(TaskConfig(max_steps=50))
    e.reset(seed=0)
    for _ in range(3):
        e.step(np.full(3, 0.5, dtype=np.float32))
    copy = pickle.loads(pickle.dumps(e))
    action = np.array([0.2, -0.3, 0.1], dtype=np.float32)
    np.testing.assert_array_equal(e.step(action)[0], copy.step(action)[0])


def test_timeouts_are_stored_as_non_terminal(tiny_hp):
    hp = tiny_hp["sac"]  # 30 random-action warm-up steps, then SAC's own actions
    max_steps = 12
    model = build_model("sac", hp, RunSettings(steps=100, max_episode_steps=max_steps), seed=0)
    model.learn(90)
    rb = model.replay_buffer
    dones, timeouts = rb.dones[: rb.pos, 0], rb.timeouts[: rb.pos, 0]
    ends = np.flatnonzero(dones)
    lengths = np.diff(np.concatenate([[-1], ends]))
    assert len(ends) >= 3
    np.testing.assert_array_equal(timeouts[ends] == 1, lengths == max_steps)
    assert np.all(timeouts[dones == 0] == 0)
    # SB3 masks the bootstrap with done * (1 - timeout): zero at every time limit.
    batch = rb._get_samples(ends)
    np.testing.assert_array_equal(batch.dones.numpy()[:, 0], 1.0 - timeouts[ends])
