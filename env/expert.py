"""Scripted expert (image-based visual servoing) and the behaviour policies built on it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from env import geometry as geo
from env.task import TaskConfig

UV = slice(13, 15)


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
    """Actions [B, 3] that drive the cube's image position towards the centre."""
    obs = np.atleast_2d(obs)
    uv = np.clip(obs[:, UV].astype(np.float64), -1.5, 1.5)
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
