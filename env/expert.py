"""Scripted experts: our image-based visual servo ("ibvs") and SurRoL's oracle ("surrol").

`expert_action` follows `task.expert`; both read the target's image point from the task's
observation layout (`image_point`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from env import geometry as geo
from env.task import TaskConfig

UV = slice(13, 15)
SURROL_UV, SURROL_WZ = slice(7, 9), 9
SURROL_FOCAL = 128.0 / geo.TAN_HALF_FOV  # fx = fy = (256 / 2) / tan(30°) = 221.7 px
SURROL_DEADBAND_PX = 8.0  # no action while ||256 (u, v)|| < 8 and |w_z| < 0.1
SURROL_DEADBAND_WZ = 0.1
SURROL_ACTION_SCALE = 0.01  # SurRoL divides by the env's action scale


def image_point(obs: np.ndarray, task: TaskConfig) -> np.ndarray:
    """The target's image point (u, v) [B, 2] in the task's observation layout."""
    return obs[:, SURROL_UV if task.observation == "surrol" else UV].astype(np.float64)


def observed_wz(obs: np.ndarray, task: TaskConfig) -> np.ndarray:
    """SurRoL's w_z [B] as the observation carries it; our 15-D observation has θ* instead,
    so 25·θ* stands in for it there."""
    if task.observation == "surrol":
        return obs[:, SURROL_WZ].astype(np.float64)
    return 25.0 * obs[:, 6].astype(np.float64)


def surrol_oracle_action(obs: np.ndarray, task: TaskConfig, gain: float = 0.5) -> np.ndarray:
    """SurRoL's oracle [B, 3]: the translational interaction matrix with depth cz = 1 on the
    scaled error e = 256 (u, v), a = gain pinv(L) e / 0.01, scaled down to max |a| = 1, and
    zero inside the deadband (||e|| < 8 and |w_z| < 0.1)."""
    obs = np.atleast_2d(obs)
    e = 256.0 * image_point(obs, task)
    eu, ev, f = e[:, 0], e[:, 1], SURROL_FOCAL
    # L = [[-f, 0, eu], [0, -f, ev]]; pinv(L) = L^T (L L^T)^-1 (L has full row rank).
    a11, a12, a22 = f * f + eu * eu, eu * ev, f * f + ev * ev
    det = a11 * a22 - a12 * a12
    y1 = (a22 * eu - a12 * ev) / det
    y2 = (a11 * ev - a12 * eu) / det
    action = np.stack([-f * y1, -f * y2, eu * y1 + ev * y2], -1) * gain / SURROL_ACTION_SCALE
    peak = np.max(np.abs(action), axis=1, keepdims=True)
    action = action / np.maximum(peak, 1.0)
    idle = (np.linalg.norm(e, axis=1) < SURROL_DEADBAND_PX) & (
        np.abs(observed_wz(obs, task)) < SURROL_DEADBAND_WZ)
    action[idle] = 0.0
    return action.astype(np.float32)


@dataclass(frozen=True)
class ExpertConfig:
    """Visual-servoing gains: the image error shrinks by `gain` per step when unsaturated."""

    gain: float = 0.5
    deadband: float = 0.0  # no action while ||(u, v)|| is below this


def image_jacobian(uv: np.ndarray, task: TaskConfig) -> np.ndarray:
    """d(u, v)/d(pan, tilt action) [B, 2, 2] for a static point, from the rotational
    interaction matrix of a pinhole camera."""
    x, y = uv[:, 0] * geo.TAN_HALF_FOV, uv[:, 1] * geo.TAN_HALF_FOV
    scale = task.pan_tilt_rate / geo.TAN_HALF_FOV
    row_u = np.stack([1.0 + x * x, x * y], -1)
    row_v = np.stack([x * y, 1.0 + y * y], -1)
    return scale * np.stack([row_u, row_v], -2)


def expert_action(obs: np.ndarray, task: TaskConfig, config: ExpertConfig) -> np.ndarray:
    """Actions [B, 3] that drive the cube's image position towards the centre (the task's
    expert: `task.expert`)."""
    obs = np.atleast_2d(obs)
    if task.expert == "surrol":
        return surrol_oracle_action(obs, task, config.gain)
    uv = np.clip(image_point(obs, task), -1.5, 1.5)
    wanted = -config.gain * uv
    jac = image_jacobian(uv, task)
    det = jac[:, 0, 0] * jac[:, 1, 1] - jac[:, 0, 1] * jac[:, 1, 0]
    pan_tilt = np.stack(
        [
            jac[:, 1, 1] * wanted[:, 0] - jac[:, 0, 1] * wanted[:, 1],
            jac[:, 0, 0] * wanted[:, 1] - jac[:, 1, 0] * wanted[:, 0],
        ],
        -1,
    ) / det[:, None]
    peak = np.max(np.abs(pan_tilt), axis=1, keepdims=True)
    pan_tilt = pan_tilt / np.maximum(peak, 1.0)
    idle = np.linalg.norm(uv, axis=1) < config.deadband
    pan_tilt[idle] = 0.0
    return np.concatenate([pan_tilt, np.zeros((len(obs), 1))], 1).astype(np.float32)


class ExpertPolicy:
    """The task's expert as a single-observation policy. `oracle_called` tells the episode
    loop that SurRoL's oracle made the last action (it damps w_z, as in SurRoL)."""

    def __init__(self, task: TaskConfig, config: ExpertConfig | None = None) -> None:
        self.task, self.config = task, config or ExpertConfig()
        self.oracle_called = task.expert == "surrol"

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return expert_action(obs, self.task, self.config)[0]
