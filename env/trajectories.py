"""Target-cube trajectories on the table plane, fully determined by a seed.

Three modes:
* ``square`` (our calibration of the paper's square): an axis-aligned square at a random
  place in the workspace, traversed at constant speed from a random point, in a random
  direction.
* ``authors_square`` (the square of the first author's public SurRoL fork): side 0.4 m,
  centre uniform in x (-0.1, 0.4), y (-0.2, 0.2); corners visited in one fixed order,
  250 samples per side, 10 samples per env step, starting at sample 1 of the first side.
* ``spline`` (SurRoL-compatible): SurRoL's random closed cubic spline through 12 points
  (3 per quadrant box), sampled at 2000 points evenly in the spline parameter and advanced
  10 samples per env step, from a random sample (``start="random"``) or, as in SurRoL's
  first episode, from sample 1 (``start="first"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import interpolate


@dataclass(frozen=True)
class SquareParams:
    """Sampling ranges of the square trajectory (metres, metres per step)."""

    side: float = 0.45
    speed: float = 0.012
    centre_x: tuple[float, float] = (-0.1, 0.3)
    centre_y: tuple[float, float] = (-0.2, 0.2)


@dataclass(frozen=True)
class SplineParams:
    """SurRoL's workspace and sampling constants for the spline trajectory."""

    workspace_x: tuple[float, float] = (-0.3, 0.6)
    workspace_y: tuple[float, float] = (-0.4, 0.4)
    samples: int = 2000
    samples_per_step: int = 10


@dataclass(frozen=True)
class AuthorsSquareParams:
    """The square of the first author's SurRoL fork, derived from SurRoL's workspace.

    Side = half the smaller workspace extent; the centre keeps the square inside it.
    """

    workspace_x: tuple[float, float] = (-0.3, 0.6)
    workspace_y: tuple[float, float] = (-0.4, 0.4)
    samples_per_side: int = 250
    samples_per_step: int = 10
    start_index: int = 1  # SurRoL loads the cube one sample after the carried index (0)

    @property
    def side(self) -> float:
        return 0.5 * min(self.workspace_x[1] - self.workspace_x[0],
                         self.workspace_y[1] - self.workspace_y[0])


def authors_square_samples(centre: np.ndarray, params: AuthorsSquareParams) -> np.ndarray:
    """The fork's closed square [4 * samples_per_side, 2]: corners (-,-), (-,+), (+,+), (+,-)
    relative to `centre`, each corner the first sample of its side, linear in between."""
    half = params.side / 2.0
    corners = centre + half * np.array([[-1, -1], [-1, 1], [1, 1], [1, -1]], dtype=float)
    frac = np.arange(params.samples_per_side)[:, None] / params.samples_per_side
    sides = [corners[k] + frac * (corners[(k + 1) % 4] - corners[k]) for k in range(4)]
    return np.concatenate(sides)


def authors_square_path(rng: np.random.Generator, params: AuthorsSquareParams,
                        steps: int) -> np.ndarray:
    """Cube xy positions [steps + 1, 2] along the fork's square, its centre drawn from `rng`."""
    side = params.side
    (x0, x1), (y0, y1) = params.workspace_x, params.workspace_y
    centre = np.array([rng.uniform(x0 + side / 2, x1 - side / 2),
                       rng.uniform(y0 + side / 2, y1 - side / 2)])
    samples = authors_square_samples(centre, params)
    # row k is the position after k - 1 steps: row 1 (the reset) is sample `start_index`
    offsets = params.samples_per_step * (np.arange(steps + 1) - 1)
    return samples[(params.start_index + offsets) % len(samples)]


def square_path(rng: np.random.Generator, params: SquareParams, steps: int) -> np.ndarray:
    """Cube xy positions [steps + 1, 2] along a random square (index t = after t env steps)."""
    centre = np.array([rng.uniform(*params.centre_x), rng.uniform(*params.centre_y)])
    half = params.side / 2.0
    corners = centre + half * np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)
    if rng.random() < 0.5:
        corners = corners[::-1]
    perimeter = 4.0 * params.side
    start = rng.uniform(0.0, perimeter)
    arc = np.mod(start + params.speed * np.arange(steps + 1), perimeter)
    edge = np.minimum((arc // params.side).astype(int), 3)
    frac = (arc - edge * params.side) / params.side
    a, b = corners[edge], corners[(edge + 1) % 4]
    return a + frac[:, None] * (b - a)


def spline_path(rng: np.random.Generator, params: SplineParams, steps: int,
                start: str = "random") -> np.ndarray:
    """Cube xy positions [steps + 1, 2] along a SurRoL-style random closed spline.

    `start`: "random" (a uniform sample, drawn last from `rng`) or "first" (sample 1, where
    SurRoL's first episode of a process starts)."""
    (x0, x1), (y0, y1) = params.workspace_x, params.workspace_y
    mean_x, mean_y = (x0 + x1) / 2, (y0 + y1) / 2
    split_x = rng.uniform(mean_x - 0.1 * (x1 - x0), mean_x + 0.1 * (x1 - x0))
    split_y = rng.uniform(mean_y - 0.1 * (y1 - y0), mean_y + 0.1 * (y1 - y0))

    def box(xa: float, xb: float, ya: float, yb: float) -> np.ndarray:
        return np.stack([rng.uniform(xa, xb, 3), rng.uniform(ya, yb, 3)], -1)

    upper_left = box(x0, split_x, split_y, y1)
    lower_left = box(x0, split_x, y0, split_y)
    lower_right = box(split_x, x1, y0, split_y)
    upper_right = box(split_x, x1, split_y, y1)
    ordered = np.concatenate(
        [
            upper_left[np.argsort(-upper_left[:, 1])],
            lower_left[np.argsort(-lower_left[:, 1])],
            lower_right[np.argsort(lower_right[:, 0])],
            upper_right[np.argsort(-upper_right[:, 0])],
        ]
    )
    closed = np.concatenate([ordered, ordered[:1]])
    tck, _ = interpolate.splprep([closed[:, 0], closed[:, 1]], s=0, per=True)
    samples = np.stack(interpolate.splev(np.linspace(0, 1, params.samples), tck), -1)
    if start == "first":  # the reset (row 1) at sample 1
        first = 1 - params.samples_per_step
    elif start == "random":
        first = int(rng.integers(params.samples))
    else:
        raise ValueError(f"unknown start {start!r}")
    index = (first + params.samples_per_step * np.arange(steps + 1)) % params.samples
    return samples[index]
