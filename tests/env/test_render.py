"""SAPIEN renders the same state the array maths describe."""

import numpy as np
import pytest

from env.batched import BatchedActiveTrack
from env.task import TaskConfig
from tests.conftest import requires_render

pytestmark = requires_render


@pytest.fixture(scope="module")
def renderer():
    from env.scene import SceneRenderer

    return SceneRenderer(TaskConfig(), image_size=256)


@pytest.mark.parametrize(
    "seed,steps,offset",
    [
        (1, 0, (0, 0)),
        (2, 40, (0, 0)),
        (3, 80, (0.6, 0.0)),
        (4, 150, (-0.4, 0.5)),
        (5, 10, (0, -0.7)),
    ],
)
@pytest.mark.slow
def test_projected_centre_matches_segmentation_centroid(renderer, seed, steps, offset):
    """Track with the expert for `steps`, then turn off-centre for 8 steps and compare."""
    from env.expert import ExpertConfig, expert_action

    sim = BatchedActiveTrack(1)
    obs = sim.reset(np.array([seed]))
    for _ in range(steps):
        obs, *_ = sim.step(expert_action(obs, sim.task, ExpertConfig()))
    for _ in range(8):
        sim.step(np.array([[offset[0], offset[1], -1.0]]))
    state = sim.observe()
    assert state["in_view"][0] and np.all(np.abs(state["uv"][0]) < 0.85)
    mask = renderer.endoscope_target_mask(sim, 0)
    rows, cols = np.nonzero(mask)
    assert len(rows) > 50
    centroid = np.array([cols.mean() + 0.5, rows.mean() + 0.5])
    projected = 128.0 * (1.0 + state["uv"][0])
    assert np.max(np.abs(centroid - projected)) < 2.0


def test_render_modes(renderer):
    import env

    e = env.ActiveTrackEnv(render_mode="rgb_array", image_size=64)
    e.reset(seed=0)
    frame = e.render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8
    # The red target is visible: some pixels are clearly red.
    red = (frame[..., 0] > 150) & (frame[..., 1] < 80) & (frame[..., 2] < 120)
    assert red.sum() > 3
    outside = e.render_third_person(160, 120)
    assert outside.shape == (120, 160, 3) and outside.std() > 5


def test_record_writes_rrd(tmp_path):
    from env.record import record_episode, reference_policy

    task = TaskConfig(max_steps=20)
    out = tmp_path / "episode.rrd"
    summary = record_episode(reference_policy("expert", task), 0, out, task=task, image_size=32)
    assert out.stat().st_size > 1000 and summary["length"] == 20
    assert not list(tmp_path.glob(".*tmp"))


def test_record_cli_replays_the_evaluation_episode(tmp_path, capsys):
    """`--run-seed S --eval-episode J` records the very episode evaluation J of run S uses."""
    from env.cli import main
    from env.evaluation import rollout_batch
    from env.expert import ExpertConfig, expert_action
    from env.seeds import evaluation_seeds

    out = tmp_path / "e.rrd"
    assert main(["record", "--out", str(out), "--run-seed", "3", "--eval-episode", "1",
                 "--image-size", "32"]) == 0
    printed = float(capsys.readouterr().out.rsplit("return ", 1)[1])
    task, config = TaskConfig(), ExpertConfig()

    def expert(obs):
        flat = obs.reshape(-1, obs.shape[-1])
        return expert_action(flat, task, config).reshape(*obs.shape[:-1], 3)

    result = rollout_batch(expert, evaluation_seeds(3, 2)[None, 1:])
    assert printed == pytest.approx(result.returns[0, 0], abs=0.06)
