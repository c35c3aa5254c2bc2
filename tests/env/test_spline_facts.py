"""SurRoL's spline (trajectory="spline") against the measured facts of the SurRoL reference
(§4.2), and what decides whether the standing camera keeps the cube for a whole episode.

A 500-step episode advances 5,000 samples, 2.5 laps of the 2,000-sample loop, so under zero
action an episode runs its full length exactly when the whole loop stays in view; with the
camera at SurRoL's start pose the loops are lost on the near side (large x), where the image
bottom meets the cube plane at x = 0.521. The standing camera's full-length fraction is
therefore the fraction of loops whose largest x stays short of that edge plus about half a
cube, and any difference in it is a difference in how far the loops reach or where the
near edge lies.
"""

import numpy as np

from env import geometry as geo
from env.batched import BatchedActiveTrack
from env.task import TaskConfig
from env.trajectories import SplineParams, spline_path

SEEDS = 2_000_000 + np.arange(200)  # the first evaluation episodes of run seed 0


def _loop(seed: int) -> np.ndarray:
    """All 2,000 samples of the episode's loop, in order (sample 0 first)."""
    params = SplineParams(samples_per_step=1)
    return spline_path(np.random.default_rng(seed), params, params.samples - 1, "first")


def test_loop_statistics_match_surrols_measured_ones():
    loops = [_loop(int(s)) for s in SEEDS]
    steps = [np.linalg.norm(np.diff(p, axis=0), axis=1) for p in loops]
    length = np.array([s.sum() for s in steps])
    spacing = np.concatenate(steps)
    spacing = spacing[spacing > 0]  # the loop's first and last samples coincide
    per_step = np.concatenate([np.linalg.norm(np.diff(p[::10], axis=0), axis=1) for p in loops])
    # SurRoL, 200 loops: length 3.24 ± 0.44 m, spacing 1.62 mm (5-95 %: 0.73-2.46 mm, max
    # 3.6 mm), about 1.6 cm per env step and up to 3.6 cm
    assert abs(length.mean() - 3.24) < 0.1 and abs(length.std() - 0.44) < 0.1
    assert abs(spacing.mean() - 1.62e-3) < 0.05e-3
    assert abs(np.percentile(spacing, 5) - 0.73e-3) < 0.05e-3
    assert abs(np.percentile(spacing, 95) - 2.46e-3) < 0.1e-3
    assert spacing.max() < 4.0e-3 and per_step.max() < 4.0e-2
    assert abs(per_step.mean() - 1.6e-2) < 0.1e-2
    # extent over the 200 loops, SurRoL about x [-0.38, 0.68], y [-0.49, 0.49]: the extremes
    # of 200 loops scatter by several cm, so only a coarse agreement is asked for
    every = np.concatenate(loops)
    low, high = every.min(0), every.max(0)
    np.testing.assert_allclose(low, [-0.38, -0.49], atol=0.08)
    np.testing.assert_allclose(high, [0.68, 0.49], atol=0.08)


def test_standing_camera_keeps_the_cube_exactly_when_the_loop_stays_short_of_the_near_edge():
    seeds = SEEDS[:100]
    task = TaskConfig(trajectory="spline", start="first", termination="surrol")
    sim = BatchedActiveTrack(len(seeds), task)
    sim.reset(seeds)
    while sim.active.any():
        sim.step(np.zeros((len(seeds), 3)))
    full = sim.t >= task.max_steps
    reach = np.array([_loop(int(s))[:, 0].max() for s in seeds])
    # the near edge of the start view on the cube plane (the image bottom)
    q = geo.START_JOINTS[None]
    rotation = geo.camera_rotation(q)
    eye = geo.eye_position(q, rotation[:, :, 2])[0]
    assert abs(eye[0] - 0.521) < 1e-3  # the bottom ray is vertical: edge at the eye's x
    # the last pixel of the cube leaves the image once its far face passes that edge
    edge = eye[0] + task.cube_side / 2
    assert np.mean(full == (reach < edge)) >= 0.97
    assert full.any() and not full.all()
