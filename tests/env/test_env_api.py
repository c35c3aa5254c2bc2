"""Gymnasium API, episode ends, seeding and the batched/single equivalence."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import env as activetrack
from env.batched import BatchedActiveTrack
from env.task import OBS_DIM, TaskConfig


def test_check_env_passes_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(activetrack.ActiveTrackEnv(), skip_render_check=True)


def test_registered_spaces_are_float32():
    e = gym.make(activetrack.ENV_ID)
    assert e.observation_space.dtype == np.float32 and e.observation_space.shape == (OBS_DIM,)
    assert e.action_space.dtype == np.float32 and e.action_space.shape == (3,)
    assert np.all(e.action_space.low == -1) and np.all(e.action_space.high == 1)
    obs, info = e.reset(seed=0)
    assert obs.dtype == np.float32 and e.observation_space.contains(obs)
    assert set(info) >= {"cube_uv", "in_view", "misorientation", "aim_point"}


def _rollout(e, seed, action):
    obs, _ = e.reset(seed=seed)
    observations, rewards = [obs], []
    while True:
        obs, r, terminated, truncated, _ = e.step(action)
        observations.append(obs)
        rewards.append(r)
        if terminated or truncated:
            return np.array(observations), np.array(rewards), terminated, truncated


def test_truncated_at_500_steps_with_expert():
    from env.expert import ExpertConfig, expert_action

    e = activetrack.ActiveTrackEnv()
    obs, _ = e.reset(seed=3)
    task, config = TaskConfig(), ExpertConfig()
    for step in range(1, 501):
        obs, _, terminated, truncated, _ = e.step(expert_action(obs, task, config)[0])
        assert not terminated
        assert truncated == (step == 500)


def test_terminated_when_cube_leaves_view():
    e = activetrack.ActiveTrackEnv()
    observations, rewards, terminated, truncated = _rollout(e, 0, np.array([1.0, 1.0, 0.0]))
    assert terminated and not truncated and len(rewards) < 500
    assert np.max(np.abs(observations[-1, 13:15])) > 1.1
    assert observations[-1, 12] == 0.0  # in_view flag


def test_same_seed_same_episode_and_different_seeds_differ():
    e1, e2 = activetrack.ActiveTrackEnv(), activetrack.ActiveTrackEnv()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (60, 3)).astype(np.float32)
    o1, _ = e1.reset(seed=42)
    o2, _ = e2.reset(seed=42)
    np.testing.assert_array_equal(o1, o2)
    for a in actions:
        s1, s2 = e1.step(a), e2.step(a)
        np.testing.assert_array_equal(s1[0], s2[0])
        assert s1[1:4] == s2[1:4]
        if s1[2] or s1[3]:
            break
    o3, _ = e1.reset(seed=43)
    assert not np.array_equal(o1, o3)


def test_reset_without_seed_is_reproducible_from_first_seed():
    e1, e2 = activetrack.ActiveTrackEnv(), activetrack.ActiveTrackEnv()
    e1.reset(seed=7)
    e2.reset(seed=7)
    np.testing.assert_array_equal(e1.reset()[0], e2.reset()[0])


@pytest.mark.parametrize("trajectory", ["square", "spline"])
def test_batched_matches_single(trajectory):
    task = TaskConfig(trajectory=trajectory)
    seeds = np.array([5, 6, 7])
    batch = BatchedActiveTrack(3, task)
    obs_b = batch.reset(seeds)
    singles = [activetrack.ActiveTrackEnv(task=task) for _ in seeds]
    obs_s = [s.reset(seed=int(seed))[0] for s, seed in zip(singles, seeds, strict=True)]
    np.testing.assert_array_equal(obs_b, np.array(obs_s))
    rng = np.random.default_rng(1)
    for _ in range(50):
        actions = rng.uniform(-0.3, 0.3, (3, 3))
        obs_b, r_b, *_ = batch.step(actions)
        for i, single in enumerate(singles):
            obs, r, *_ = single.step(actions[i].astype(np.float32))
            np.testing.assert_allclose(obs, obs_b[i], atol=1e-6)
            assert r == pytest.approx(r_b[i], abs=1e-6)


def test_square_path_is_a_square_at_constant_speed():
    from env.trajectories import SquareParams, square_path

    params = SquareParams()
    path = square_path(np.random.default_rng(0), params, 499)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert np.all(steps <= params.speed + 1e-12)
    assert np.median(steps) == pytest.approx(params.speed)
    assert np.ptp(path[:, 0]) == pytest.approx(params.side, abs=1e-9)
    assert np.ptp(path[:, 1]) == pytest.approx(params.side, abs=1e-9)
