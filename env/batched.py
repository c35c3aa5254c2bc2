"""A batch of ActiveTrack episodes stepped together with array maths (no renderer needed)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium.error import ResetNeeded

from env import geometry as geo
from env.silhouette import visible_centroid
from env.task import (
    OBS_DIM,
    OBS_HIGH,
    OBS_LOW,
    TaskConfig,
    lost_from_view,
    reward,
    surrol_out_of_view,
    surrol_reward,
)
from env.trajectories import authors_square_path, spline_path, square_path

WZ_GAIN, WZ_DAMPING = 25.0, 0.1  # SurRoL: w_z = 25 dz exp(-0.1 ||e||), e the oracle's error
WZ_ROLL = 0.05  # SurRoL's roll turn per step per unit w_z (0.05 × 25 = 1.25 dz)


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
        path = spline_path(rng, task.spline, task.max_steps + 1, task.start)
    elif task.trajectory == "authors_square":
        path = authors_square_path(rng, task.authors_square, task.max_steps + 1)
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
        # SurRoL's roll command w_z (lagged a step) and the oracle's last scaled pixel error.
        self.wz = np.zeros(num_envs)
        self.oracle_error = np.zeros((num_envs, 2))
        self._point = np.zeros((num_envs, 2))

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
        self.wz = np.zeros(self.num_envs)
        self.oracle_error = np.zeros((self.num_envs, 2))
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
        if self.task.termination == "surrol":  # the centroid of the visible pixels
            point, in_view = visible_centroid(cube, self.task.cube_side / 2, eye, rotation)
        else:
            point, in_view = uv, (depth > 0) & (np.abs(uv) <= 1.0).all(-1)
        self._point = point
        if self.task.observation == "surrol":
            low, high = self.task.obs_bounds
            tip, euler = geo.surrol_tip_pose(self.joints, self._rcm_axes)
            obs = np.empty((self.num_envs, len(low)), dtype=np.float32)
            obs[:, 0:3], obs[:, 3:6], obs[:, 6] = tip, euler, in_view
            obs[:, 7:9], obs[:, 9] = point, self.wz
            obs = np.minimum(np.maximum(obs, low), high)
        else:
            obs = np.empty((self.num_envs, OBS_DIM), dtype=np.float32)
            obs[:, 0:3], obs[:, 3:6], obs[:, 6] = eye, -back, theta
            obs[:, 7:10], obs[:, 10:12], obs[:, 12], obs[:, 13:15] = cube, velocity, in_view, point
            obs = np.minimum(np.maximum(obs, OBS_LOW), OBS_HIGH)
        return {
            "obs": obs,
            "uv": uv,
            "point": point,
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
        surrol_roll = task.roll == "surrol"
        new = geo.joints_after_turn(
            self.joints, rate * a[:, 0], rate * a[:, 1], 0.0 if surrol_roll else task.roll_gain,
            self._rcm_axes,
        )
        if surrol_roll:  # our roll joint turns opposite to dz: +0.05 w_z reduces |dz|
            new[:, 3] = geo.wrap_angle(new[:, 3] + WZ_ROLL * self.wz)
        new[:, 2] = np.minimum(
            np.maximum(new[:, 2] - task.insertion_rate * a[:, 2], geo.JOINT_LOW[2]),
            geo.JOINT_HIGH[2],
        )
        self.joints = np.where(self.active[:, None], new, self.joints)
        self._rcm_axes = None

    def update_wz(self, active: np.ndarray, oracle: np.ndarray | None) -> None:
        """SurRoL's w_z, computed before the motion (so it lags a step): 25 dz, damped by
        exp(-0.1 ||e||) with e the scaled pixel error (256 (u, v)) of the last observation
        SurRoL's oracle acted on; `oracle` [N] marks the episodes whose action it made now."""
        if oracle is not None:
            fresh = active & np.asarray(oracle, dtype=bool).reshape(self.num_envs)
            self.oracle_error[fresh] = 256.0 * self._point[fresh]
        rotation = geo.WORLD_R_RCM @ geo.rcm_rotation(self.joints)
        damping = np.exp(-WZ_DAMPING * np.linalg.norm(self.oracle_error, axis=1))
        self.wz = np.where(active, WZ_GAIN * geo.surrol_dz(rotation) * damping, self.wz)

    def step(
        self, actions: np.ndarray, oracle: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance active episodes; returns obs, reward, terminated, truncated, info arrays.

        Episodes that were already finished are left untouched and report reward 0; their
        actions are ignored, whatever they are. `oracle` [N] (optional) marks actions made by
        SurRoL's oracle, which damps w_z (`update_wz`). ResetNeeded before the first `reset`;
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
        task = self.task
        if "surrol" in (task.reward, task.observation, task.roll):
            self.update_wz(was_active, oracle)
        self.apply_action(actions)
        self.t = np.where(was_active, self.t + 1, self.t)
        state = self.observe()
        if task.reward == "surrol":
            r = surrol_reward(state["point"], self.wz)
        else:
            r = reward(state["point"], state["theta"], task.misorientation_weight)
        if task.termination == "surrol":
            lost = (state["depth"] <= 0.0) | surrol_out_of_view(state["point"])
        else:
            lost = lost_from_view(state["uv"], state["depth"], task.view_limit)
        terminated = was_active & lost
        truncated = was_active & ~terminated & (self.t >= self.task.max_steps)
        self.active = was_active & ~terminated & ~truncated
        r = np.where(was_active, r, 0.0)
        return state["obs"], r, terminated, truncated, state
