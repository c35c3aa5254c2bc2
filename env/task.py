"""ActiveTrack task constants, observation layout, reward and termination (pure functions)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from env.trajectories import SplineParams, SquareParams

OBS_NAMES: tuple[str, ...] = (
    "eye_x", "eye_y", "eye_z",            # camera eye position, world frame (m)
    "axis_x", "axis_y", "axis_z",         # optical-axis unit vector, world frame
    "misorientation",                      # θ*, roll error about the optical axis (rad)
    "cube_x", "cube_y", "cube_z",         # target-cube centre, world frame (m)
    "cube_vx", "cube_vy",                 # target-cube displacement over the last step (m)
    "in_view",                             # 1 if the cube centre projects inside the image
    "cube_u", "cube_v",                   # cube centre in normalised image coords (u right, v down)
)  # fmt: skip
OBS_DIM = len(OBS_NAMES)
ACT_DIM = 3
OBS_LOW = np.array(
    [-2, -2, -2, -1, -1, -1, -np.pi, -2, -2, -2, -0.1, -0.1, 0, -10, -10], dtype=np.float32
)
OBS_HIGH = -OBS_LOW
OBS_HIGH[12] = 1.0


@dataclass(frozen=True)
class TaskConfig:
    """Every constant that defines the task; the defaults are the paper's square task."""

    trajectory: Literal["square", "spline"] = "square"
    max_steps: int = 500
    square: SquareParams = field(default_factory=SquareParams)
    spline: SplineParams = field(default_factory=SplineParams)
    cube_height: float = 0.05  # cube centre above the table (SurRoL holds it at 0.05 m)
    cube_side: float = 0.08
    pan_tilt_rate: float = 0.025  # rad per step per unit action (SurRoL cVc)
    insertion_rate: float = 0.0005  # m per step per unit action; positive action retracts
    roll_gain: float = 1.25  # automatic roll correction per step (SurRoL: Δroll ≈ -1.25·θ*)
    view_limit: float = 1.1  # terminate once |u| or |v| exceeds this
    misorientation_weight: float = 0.1  # λ in the paper's reward
    n_distractors: int = 18
    distractor_clearance: float = 0.12  # min distance between cube centres (m)
    path_clearance: float = 0.1  # min distance of a distractor from the target's path (m)
    distractor_area: tuple[tuple[float, float], tuple[float, float]] = ((-0.5, 0.6), (-0.4, 0.4))


def reward(uv: np.ndarray, theta: np.ndarray, weight: float) -> np.ndarray:
    """Paper reward r = 1 - (||p_t - p_c||_2 + λ|θ*|) with p in normalised image coordinates."""
    return 1.0 - (np.sqrt((uv * uv).sum(-1)) + weight * np.abs(theta))


def lost_from_view(uv: np.ndarray, depth: np.ndarray, limit: float) -> np.ndarray:
    """True where the cube left the view: behind the camera or beyond `limit` in u or v."""
    return (depth <= 0.0) | (np.abs(uv) > limit).any(axis=-1)
