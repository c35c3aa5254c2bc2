"""A batch of ActiveTrack episodes stepped together with array maths (no renderer needed)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium.error import ResetNeeded

from env import geometry as geo
from env.task import (
    OBS_DIM,
    OBS_HIGH,
    OBS_LOW,
    TaskConfig,
    lost_from_view,
    reward,
)
from env.trajectories import spline_path, square_path


@dataclass
class EpisodeLayout:
    """What a seed fixes for one episode: the cube's path and the distractors' poses."""

    path: np.ndarray  # [max_steps + 2, 2]; row k is the cube xy after k - 1 steps
    distractors: np.ndarray  # [n, 3]: x, y, yaw


def sample_layout(seed: int, task: TaskConfig) -> EpisodeLayout:
    """Draw an episode's trajectory and distractor placement from its seed."""
    rng = np.random.default_rng(seed)
    if task.trajectory == "square":
        path = square_path(rng, task.square, task.max_steps + 1)
    elif task.trajectory == "spline":
        path = spline_path(rng, task.spline, task.max_steps + 1)
    else:
        raise ValueError(f"unknown trajectory mode {task.trajectory!r}")
    return EpisodeLayout(path=path, distractors=_place_distractors(rng, task, path))


def _place_distractors(rng: np.random.Generator, task: TaskConfig, path: np.ndarray) -> np.ndarray:
    (x0, x1), (y0, y1) = task.distractor_area
    placed: list[np.ndarray] = []
    for _ in range(task.n_distractors):
        for _attempt in range(200):
            xy = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            yaw = rng.uniform(-np.pi, np.pi)
            far_from_path = np.min(np.linalg.norm(path - xy, axis=1)) >= task.path_clearance
            far_from_cubes = all(
                np.linalg.norm(xy - p[:2]) >= task.distractor_clearance for p in placed
            )
            if far_from_path and far_from_cubes:
                placed.append(np.array([xy[0], xy[1], yaw]))
                break
    return np.array(placed).reshape(-1, 3)


class BatchedActiveTrack:
    """N ActiveTrack episodes with shared constants, stepped in lock-step.

    Episodes that have ended keep their last state; `active` tells which are still running.
    """

    def __init__(self, num_envs: int, task: TaskConfig | None = None) -> None:
        self.num_envs = num_envs
        self.task = task or TaskConfig()
        self.joints = np.tile(geo.START_JOINTS, (num_envs, 1))
        self.paths = np.zeros((num_envs, self.task.max_steps + 2, 2))
        self.distractors: list[np.ndarray] = [np.zeros((0, 3))] * num_envs
        self.t = np.zeros(num_envs, dtype=np.int64)
        self.active = np.zeros(num_envs, dtype=bool)
        self.seeds = np.zeros(num_envs, dtype=np.int64)
        self._rcm_axes: np.ndarray | None = None  # rcm_rotation(joints), cached by observe()
        self._was_reset = False

    # --- state ----------------------------------------------------------------------------
    def reset(self, seeds: np.ndarray) -> np.ndarray:
        """Start every episode from its seed; returns observations [N, OBS_DIM]."""
        seeds = np.asarray(seeds, dtype=np.int64).reshape(self.num_envs)
        for i, seed in enumerate(seeds):
            layout = sample_layout(int(seed), self.task)
            self.paths[i] = layout.path
            self.distractors[i] = layout.distractors
        self.seeds = seeds.copy()
        self.joints = np.tile(geo.START_JOINTS, (self.num_envs, 1))
        self.t = np.zeros(self.num_envs, dtype=np.int64)
        self.active = np.ones(self.num_envs, dtype=bool)
        self._rcm_axes = None
        self._was_reset = True
        return self.observe()["obs"]

    def camera(self) -> tuple[np.ndarray, np.ndarray]:
        """Eye positions [N, 3] and camera rotations [N, 3, 3] (columns right, up, back)."""
        rotation = geo.camera_rotation(self.joints)
        return geo.eye_position(self.joints, rotation[:, :, 2]), rotation

    def aim_points(self) -> np.ndarray:
        """Where each optical axis meets the cube's plane, [N, 3]."""
        eye, rotation = self.camera()
        return geo.aim_point(eye, rotation[:, :, 2], self.task.cube_height)

    def cube_position(self) -> np.ndarray:
        """Cube centres [N, 3] in the world."""
        rows = np.arange(self.num_envs)
        xy = self.paths[rows, self.t + 1]
        return np.concatenate([xy, np.full((self.num_envs, 1), self.task.cube_height)], 1)

    def observe(self) -> dict[str, np.ndarray]:
        """Observation and the derived quantities that reward and termination use."""
        self._rcm_axes = geo.rcm_rotation(self.joints)
        rotation = geo.WORLD_R_RCM @ self._rcm_axes
        back = rotation[:, :, 2]
        eye = geo.eye_position(self.joints, back)
        theta = geo.misorientation(self.joints)
        rows = np.arange(self.num_envs)
        xy = self.paths[rows, self.t + 1]
        velocity = xy - self.paths[rows, self.t]
        cube = np.empty((self.num_envs, 3))
        cube[:, :2], cube[:, 2] = xy, self.task.cube_height
        uv, depth = geo.project(cube, eye, rotation)
        in_view = (depth > 0) & (np.abs(uv) <= 1.0).all(-1)
        obs = np.empty((self.num_envs, OBS_DIM), dtype=np.float32)
        obs[:, 0:3], obs[:, 3:6], obs[:, 6] = eye, -back, theta
        obs[:, 7:10], obs[:, 10:12], obs[:, 12], obs[:, 13:15] = cube, velocity, in_view, uv
        return {
            "obs": np.minimum(np.maximum(obs, OBS_LOW), OBS_HIGH),
            "uv": uv,
            "depth": depth,
            "theta": theta,
            "eye": eye,
            "rotation": rotation,
            "cube": cube,
            "in_view": in_view,
        }

    # --- dynamics -------------------------------------------------------------------------
    def apply_action(self, actions: np.ndarray) -> None:
        """Move the cameras of active episodes by one step of camera-frame velocity.

        Pan turns about the camera's up axis and tilt about its right axis, both about the
        RCM; insertion moves along the shaft (positive action retracts).
        """
        task = self.task
        a = np.minimum(np.maximum(np.reshape(actions, (self.num_envs, 3)), -1.0), 1.0)
        rate = task.pan_tilt_rate
        if self._rcm_axes is None:
            self._rcm_axes = geo.rcm_rotation(self.joints)
        new = geo.joints_after_turn(
            self.joints, rate * a[:, 0], rate * a[:, 1], task.roll_gain, self._rcm_axes
        )
        new[:, 2] = np.minimum(
            np.maximum(new[:, 2] - task.insertion_rate * a[:, 2], geo.JOINT_LOW[2]),
            geo.JOINT_HIGH[2],
        )
        self.joints = np.where(self.active[:, None], new, self.joints)
        self._rcm_axes = None

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance active episodes; returns obs, reward, terminated, truncated, info arrays.

        Episodes that were already finished are left untouched and report reward 0; their
        actions are ignored, whatever they are. ResetNeeded before the first `reset`;
        ValueError for a NaN or infinite action of an active episode.
        """
        if not self._was_reset:
            raise ResetNeeded("BatchedActiveTrack.step called before reset")
        actions = np.reshape(actions, (self.num_envs, 3))
        bad = self.active & ~np.isfinite(actions).all(axis=1)
        if bad.any():
            rows = np.flatnonzero(bad)[:5].tolist()
            raise ValueError(f"non-finite action (NaN or inf) for active episode(s) {rows}")
        was_active = self.active.copy()
        self.apply_action(actions)
        self.t = np.where(was_active, self.t + 1, self.t)
        state = self.observe()
        r = reward(state["uv"], state["theta"], self.task.misorientation_weight)
        terminated = was_active & lost_from_view(state["uv"], state["depth"], self.task.view_limit)
        truncated = was_active & ~terminated & (self.t >= self.task.max_steps)
        self.active = was_active & ~terminated & ~truncated
        r = np.where(was_active, r, 0.0)
        return state["obs"], r, terminated, truncated, state
