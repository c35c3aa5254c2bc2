"""The environment refuses steps it cannot give a meaning: before reset, after the episode
ended (Gymnasium env) and with NaN or infinite actions; rollout_batch is unaffected."""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env

from env.batched import BatchedActiveTrack
from env.evaluation import rollout_batch
from env.gym_env import ActiveTrackEnv
from env.task import TaskConfig

SHORT = TaskConfig(max_steps=5)
BAD_ACTIONS = [[np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [0.0, 0.0, -np.inf]]


def _run_to_end(e: ActiveTrackEnv, action: np.ndarray) -> tuple[bool, bool]:
    while True:
        _, _, terminated, truncated, _ = e.step(action)
        if terminated or truncated:
            return terminated, truncated


def test_gym_step_before_reset_raises() -> None:
    e = ActiveTrackEnv(task=SHORT)
    with pytest.raises(ResetNeeded, match="before reset"):
        e.step(np.zeros(3, np.float32))


def test_gym_step_after_truncation_raises_until_reset() -> None:
    e = ActiveTrackEnv(task=SHORT)
    e.reset(seed=0)
    assert _run_to_end(e, np.zeros(3, np.float32)) == (False, True)
    for _ in range(2):
        with pytest.raises(ResetNeeded, match="after the episode ended"):
            e.step(np.zeros(3, np.float32))
    e.reset(seed=0)
    assert e.step(np.zeros(3, np.float32))[1] > 0.0  # a real step again


def test_gym_step_after_termination_raises() -> None:
    e = ActiveTrackEnv()
    e.reset(seed=0)
    assert _run_to_end(e, np.array([1.0, 1.0, 0.0], np.float32)) == (True, False)
    with pytest.raises(ResetNeeded):
        e.step(np.zeros(3, np.float32))


@pytest.mark.parametrize("action", BAD_ACTIONS)
def test_gym_non_finite_action_raises(action: list[float]) -> None:
    e = ActiveTrackEnv(task=SHORT)
    e.reset(seed=0)
    before = e.sim.joints.copy()
    with pytest.raises(ValueError, match="non-finite"):
        e.step(np.array(action, np.float32))
    np.testing.assert_array_equal(e.sim.joints, before)  # the state is untouched
    e.step(np.zeros(3, np.float32))  # and the episode goes on


def test_gym_wrong_action_size_raises() -> None:
    e = ActiveTrackEnv(task=SHORT)
    e.reset(seed=0)
    with pytest.raises(ValueError, match="3 entries"):
        e.step(np.zeros(4, np.float32))


def test_check_env_still_passes() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(ActiveTrackEnv(task=SHORT), skip_render_check=True)


def test_batched_step_before_reset_raises() -> None:
    sim = BatchedActiveTrack(2, SHORT)
    with pytest.raises(ResetNeeded, match="before reset"):
        sim.step(np.zeros((2, 3)))


@pytest.mark.parametrize("action", BAD_ACTIONS)
def test_batched_non_finite_action_of_an_active_episode_raises(action: list[float]) -> None:
    sim = BatchedActiveTrack(2, SHORT)
    sim.reset(np.array([0, 1]))
    with pytest.raises(ValueError, match=r"non-finite action .* \[1\]"):
        sim.step(np.array([[0.0, 0.0, 0.0], action]))


def test_batched_ignores_actions_of_finished_episodes() -> None:
    sim = BatchedActiveTrack(2, TaskConfig())
    sim.reset(np.array([0, 1]))
    while sim.active[0]:  # episode 0 runs off the view; episode 1 holds still
        sim.step(np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]))
    assert sim.active[1]
    joints = sim.joints[0].copy()
    sim.step(np.array([[np.nan, np.inf, np.nan], [0.0, 0.0, 0.0]]))
    np.testing.assert_array_equal(sim.joints[0], joints)


def test_rollout_batch_is_unchanged_by_garbage_for_finished_episodes() -> None:
    seeds = np.arange(2_000_000, 2_000_006).reshape(2, 3)

    def policy(lengths: np.ndarray | None) -> Callable[[np.ndarray], np.ndarray]:
        step = {"k": 0}

        def act(obs: np.ndarray) -> np.ndarray:
            rng = np.random.default_rng(step["k"])
            actions = rng.uniform(-1, 1, (*obs.shape[:-1], 3))
            actions[..., 0] += 0.5  # drift: episodes end at different steps
            if lengths is not None:
                actions[lengths <= step["k"]] = np.nan  # only finished episodes
            step["k"] += 1
            return actions

        return act

    clean = rollout_batch(policy(None), seeds, keep_paths=1)
    assert len(set(clean.lengths.ravel().tolist())) > 1
    noisy = rollout_batch(policy(clean.lengths), seeds, keep_paths=1)
    np.testing.assert_array_equal(clean.returns, noisy.returns)
    np.testing.assert_array_equal(clean.lengths, noisy.lengths)
    for a, b in zip(clean.paths[0], noisy.paths[0], strict=True):
        np.testing.assert_array_equal(a["aim_xy"], b["aim_xy"])


def test_rollout_batch_refuses_nan_for_a_running_episode() -> None:
    with pytest.raises(ValueError, match="non-finite"):
        rollout_batch(lambda o: np.full((*o.shape[:-1], 3), np.nan), np.array([[2_000_000]]))


@pytest.mark.parametrize("kwargs, message", [
    ({"trajectory": "spline", "task": {"trajectory": "square"}}, "conflicts with the task"),
    ({"image_size": -5}, "image_size must be an integer in"),
    ({"task": "nope"}, "unknown task 'nope'; named tasks: square"),
    ({"task": 3}, "task must be a TaskConfig"),
])
def test_conflicting_or_bad_constructor_arguments_are_refused(kwargs, message):
    import gymnasium as gym

    from env import ENV_ID

    with pytest.raises(ValueError, match=message):
        gym.make(ENV_ID, **kwargs)


def test_a_named_task_through_gymnasium_make():
    import gymnasium as gym

    from env import ENV_ID
    from env.modes import MODES

    made = gym.make(ENV_ID, task="authors")
    assert made.unwrapped.task == MODES["authors"][0]
