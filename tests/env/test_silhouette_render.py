"""The analytic visible-pixel centroid (env.silhouette) against SAPIEN's segmentation."""

import numpy as np
import pytest

from env import geometry as geo
from env.batched import BatchedActiveTrack
from env.silhouette import _CORNERS, _centroid, _clip, _hull, visible_centroid
from env.task import TaskConfig
from tests.conftest import requires_render

pytestmark = requires_render
TASK = TaskConfig(trajectory="authors_square", termination="surrol")


@pytest.fixture(scope="module")
def renderer():
    from env.scene import SceneRenderer

    return SceneRenderer(TASK, image_size=256)


def _pose(rng: np.random.Generator, seed: int, occlude: bool):
    """A random camera pose near the cube (the cube anywhere in the image, at the border
    too); with `occlude`, a distractor moved between the cube and the camera."""
    sim = BatchedActiveTrack(1, TASK)
    sim.reset(np.array([seed]))
    sim.t[:] = rng.integers(0, 400)
    cube = sim.cube_position()
    offset = np.array([rng.uniform(-0.55, 0.55), rng.uniform(-0.55, 0.55), 0.0])
    sim.joints = geo.joints_looking_at(cube + offset, insertion=rng.uniform(0.0, 0.1))
    sim.joints[0, 3] += rng.uniform(-0.3, 0.3)
    eye, rotation = sim.camera()
    if occlude:
        toward = eye[0, :2] - cube[0, :2]
        toward /= np.linalg.norm(toward)
        side = np.array([-toward[1], toward[0]])
        placed = sim.distractors[0].copy()
        placed[0, :2] = cube[0, :2] + rng.uniform(0.06, 0.14) * toward + rng.uniform(
            -0.06, 0.06) * side
        sim.distractors[0] = placed
    return sim, cube, eye, rotation


def _silhouette_pixels(cube, eye, rotation) -> float:
    corners = (cube[:, None, :] + 0.04 * _CORNERS[None]).reshape(-1, 3)
    uv, _ = geo.project(corners, np.repeat(eye, 8, 0), np.repeat(rotation, 8, 0))
    return _centroid(_clip(_hull([tuple(p) for p in uv])))[0] * 128 * 128


@pytest.mark.slow
@pytest.mark.parametrize("occlude", [False, True])
def test_visible_centroid_matches_the_segmentation(renderer, occlude):
    """Unoccluded: within 1.5 px (measured: at most 1.2 px). Occluded by a distractor: the
    analytic centroid ignores the occluder, so the error grows with the hidden part; at
    least half visible: within 6 px (measured 5.2 px at most, median 2.3 px)."""
    rng = np.random.default_rng(11 if occlude else 10)
    errors, hidden_share = [], []
    for k in range(60 if occlude else 40):
        sim, cube, eye, rotation = _pose(rng, 9000 + k, occlude)
        renderer._layout_seed = None  # the distractors may have moved
        uv, visible = visible_centroid(cube, 0.04, eye, rotation)
        rows, cols = np.nonzero(renderer.endoscope_target_mask(sim, 0))
        if not visible[0]:
            assert len(rows) <= 3  # at most a sliver that the clipped silhouette misses
            continue
        if len(rows) == 0:
            continue  # wholly hidden behind a distractor: SurRoL would use the projection
        expected = np.array([cols.mean(), rows.mean()])  # SurRoL: moments of pixel indices
        errors.append(np.abs(expected - 128.0 * (1.0 + uv[0])).max())
        hidden_share.append(1.0 - len(rows) / _silhouette_pixels(cube, eye, rotation))
    errors, hidden_share = np.array(errors), np.array(hidden_share)
    assert len(errors) >= 25
    if not occlude:
        assert (np.abs(hidden_share) < 0.1).mean() > 0.9
        assert errors.max() < 1.5
    else:
        mostly = hidden_share < 0.5
        assert (hidden_share > 0.1).sum() >= 10  # the occluder does hide part of the cube
        assert errors[mostly].max() < 6.0 and np.median(errors[mostly]) < 3.5
