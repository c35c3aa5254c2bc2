"""ActiveTrack task constants, observation layout, reward and termination (pure functions)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from env.trajectories import AuthorsSquareParams, SplineParams, SquareParams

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

# SurRoL's 10-D observation (observation="surrol"), SurRoL's order and frames.
SURROL_OBS_NAMES: tuple[str, ...] = (
    "tip_x", "tip_y", "tip_z",            # camera (tool-tip) position in the RCM frame (m)
    "tip_roll", "tip_pitch", "tip_yaw",   # its x-y-z Euler angles in the RCM frame (rad)
    "in_view",                             # 1 if any pixel of the target is visible
    "centroid_u", "centroid_v",           # image point of the target (u right, v down)
    "wz",                                  # SurRoL's roll command 25·dz·exp(-0.1‖e‖), lagged
)  # fmt: skip
SURROL_OBS_LOW = np.array([-1, -1, -1, -np.pi, -np.pi, -np.pi, 0, -10, -10, -100],
                          dtype=np.float32)
SURROL_OBS_HIGH = -SURROL_OBS_LOW
SURROL_OBS_HIGH[6] = 1.0

# Every task option, its values and (first) today's default. The grid (pipeline/grid/experiments.py)
# reads this literal from the source, as it may not import env: keep it a literal.
TASK_OPTIONS: dict[str, tuple[str, ...]] = {
    "trajectory": ("square", "spline", "authors_square"),
    "start": ("random", "first"),
    "reward": ("paper", "surrol"),
    "termination": ("centre", "surrol"),
    "expert": ("ibvs", "surrol"),
    "observation": ("replica", "surrol"),
    "roll": ("level", "surrol"),
}


@dataclass(frozen=True)
class TaskConfig:
    """Every constant that defines the task; the defaults are the paper's square task.

    Options (TASK_OPTIONS; the first value of each is the default):
    * ``trajectory``: our square, SurRoL's spline, or the square of the authors' fork.
    * ``start``: the spline's first sample: uniform ("random") or sample 1 ("first").
    * ``reward``: the paper's formula or SurRoL's code (`surrol_reward`).
    * ``termination``: the projected centre beyond ±view_limit ("centre"), or SurRoL's rule
      ("surrol"): the centroid of the target's visible pixels leaves -1.2 < u < 1.1,
      -1.1 < v < 1.1, the projected centre standing in once no pixel is visible. That
      image point is then also the one the reward and the observation use.
    * ``expert``: our visual servo ("ibvs") or SurRoL's oracle ("surrol").
    * ``observation``: our 15-D observation or SurRoL's 10-D one.
    * ``roll``: the automatic roll correction removes `roll_gain` times the roll error from
      a level horizon ("level"), or, as SurRoL's controller, turns by 0.05·w_z about the
      optical axis, w_z = 25·dz (damped during oracle rollouts), dz SurRoL's misorientation
      about world z relative to the all-zero-joint camera ("surrol").
    """

    trajectory: Literal["square", "spline", "authors_square"] = "square"
    max_steps: int = 500
    square: SquareParams = field(default_factory=SquareParams)
    spline: SplineParams = field(default_factory=SplineParams)
    authors_square: AuthorsSquareParams = field(default_factory=AuthorsSquareParams)
    start: Literal["random", "first"] = "random"
    reward: Literal["paper", "surrol"] = "paper"
    termination: Literal["centre", "surrol"] = "centre"
    expert: Literal["ibvs", "surrol"] = "ibvs"
    observation: Literal["replica", "surrol"] = "replica"
    roll: Literal["level", "surrol"] = "level"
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

    def __post_init__(self) -> None:
        for name, values in TASK_OPTIONS.items():
            if getattr(self, name) not in values:
                raise ValueError(f"unknown {name} {getattr(self, name)!r}; expected one of "
                                 f"{', '.join(values)}")

    @property
    def obs_dim(self) -> int:
        return len(self.obs_names)

    @property
    def obs_names(self) -> tuple[str, ...]:
        return SURROL_OBS_NAMES if self.observation == "surrol" else OBS_NAMES

    @property
    def obs_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        if self.observation == "surrol":
            return SURROL_OBS_LOW, SURROL_OBS_HIGH
        return OBS_LOW, OBS_HIGH

    def options(self) -> dict[str, str]:
        """The task options (TASK_OPTIONS) and their values."""
        return {name: getattr(self, name) for name in TASK_OPTIONS}


def reward(uv: np.ndarray, theta: np.ndarray, weight: float) -> np.ndarray:
    """Paper reward r = 1 - (||p_t - p_c||_2 + λ|θ*|) with p in normalised image coordinates."""
    return 1.0 - (np.sqrt((uv * uv).sum(-1)) + weight * np.abs(theta))


def surrol_reward(uv: np.ndarray, wz: np.ndarray) -> np.ndarray:
    """SurRoL's reward r = 1 - (||c||_2 / 2 + 0.1 |w_z|), c the target's image point."""
    return 1.0 - (np.sqrt((uv * uv).sum(-1)) / 2.0 + 0.1 * np.abs(wz))


def lost_from_view(uv: np.ndarray, depth: np.ndarray, limit: float) -> np.ndarray:
    """True where the cube left the view: behind the camera or beyond `limit` in u or v."""
    return (depth <= 0.0) | (np.abs(uv) > limit).any(axis=-1)


def surrol_out_of_view(uv: np.ndarray) -> np.ndarray:
    """SurRoL's termination test on the image point: outside -1.2 < u < 1.1, -1.1 < v < 1.1."""
    u, v = uv[..., 0], uv[..., 1]
    return ~((u > -1.2) & (u < 1.1) & (v > -1.1) & (v < 1.1))
