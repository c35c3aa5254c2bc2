"""Task options (env.task.TASK_OPTIONS): the authors' square, SurRoL's reward, termination,
oracle, observation and roll correction, and how the options travel with the data."""

import json

import gymnasium as gym
import numpy as np
import pytest

import env as activetrack
from env import geometry as geo
from env.batched import BatchedActiveTrack, sample_layout
from env.expert import SURROL_FOCAL, ExpertPolicy, surrol_oracle_action
from env.silhouette import visible_centroid
from env.task import TASK_OPTIONS, TaskConfig, surrol_out_of_view, surrol_reward
from env.trajectories import AuthorsSquareParams, authors_square_samples

AUTHORS = TaskConfig(trajectory="authors_square", reward="surrol", termination="surrol",
                     expert="surrol", observation="surrol", roll="surrol")


def test_defaults_are_todays_task_and_unknown_values_are_refused():
    task = TaskConfig()
    assert task.options() == {name: values[0] for name, values in TASK_OPTIONS.items()}
    assert task.obs_dim == 15 and AUTHORS.obs_dim == 10
    with pytest.raises(ValueError, match="unknown reward 'mine'"):
        TaskConfig(reward="mine")  # type: ignore[arg-type]


def test_authors_square_geometry_and_timing():
    params = AuthorsSquareParams()
    assert params.side == pytest.approx(0.4)
    samples = authors_square_samples(np.array([0.1, 0.0]), params)
    assert samples.shape == (1000, 2)
    corners = samples[::250]  # each corner is the first sample of its side
    np.testing.assert_allclose(corners, [[-0.1, -0.2], [-0.1, 0.2], [0.3, 0.2], [0.3, -0.2]])
    centres, starts = [], []
    for seed in range(200):
        path = sample_layout(seed, AUTHORS).path
        step = np.linalg.norm(np.diff(path, axis=0), axis=1)
        corner = step[np.abs(step - 0.016) > 1e-9]  # 4 corners a lap, 100 steps a lap
        assert len(corner) <= 21 and (corner > 0.016 / np.sqrt(2) - 1e-9).all()
        low = path.min(0)
        centres.append(low + 0.2)
        starts.append(path[1] - low)  # the reset: sample 1 of the first side, from (-, -)
    centres = np.array(centres)
    assert centres[:, 0].min() > -0.1 and centres[:, 0].max() < 0.4
    assert centres[:, 1].min() > -0.2 and centres[:, 1].max() < 0.2
    np.testing.assert_allclose(starts, np.tile([0.0, 0.4 / 250], (200, 1)), atol=1e-12)


def test_spline_start_first_begins_at_sample_one():
    random_start = sample_layout(3, TaskConfig(trajectory="spline")).path
    first = sample_layout(3, TaskConfig(trajectory="spline", start="first")).path
    assert first.shape == random_start.shape
    # the same loop (the start is drawn last), entered at sample 1 at the reset
    d = np.linalg.norm(random_start[:, None] - first[None], axis=-1).min(1)
    assert d.max() < 0.02
    assert not np.allclose(first[1], random_start[1])


def test_surrol_reward_and_bounds():
    uv = np.array([[0.0, 0.0], [0.6, -0.8], [-1.15, 0.0], [1.15, 0.0]])
    np.testing.assert_allclose(surrol_reward(uv, np.array([0.0, 1.0, 0.0, 0.0])),
                               [1.0, 1.0 - 0.5 - 0.1, 1 - 0.575, 1 - 0.575])
    assert surrol_out_of_view(uv).tolist() == [False, False, False, True]  # -1.2 < u < 1.1
    assert surrol_out_of_view(np.array([[0.0, -1.15], [-1.25, 0.0]])).all()


def _camera_at(points: np.ndarray, insertion: float = 0.02):
    joints = geo.joints_looking_at(points, insertion)
    rotation = geo.camera_rotation(joints)
    return geo.eye_position(joints, rotation[:, :, 2]), rotation


def test_visible_centroid_inside_at_the_border_and_outside():
    cube = np.array([[0.1, 0.0, 0.05]])
    eye, rot = _camera_at(cube)
    uv, visible = visible_centroid(cube, 0.04, eye, rot)
    assert visible[0] and np.abs(uv[0]).max() < 0.02  # centred: close to the projection
    # aim away until the cube's centre projects beyond the border: part of it stays visible
    for shift, inside in ((0.72, True), (0.80, False)):
        eye, rot = _camera_at(cube + np.array([[0.0, -shift, 0.0]]))
        centre, _ = geo.project(cube, eye, rot)
        uv, visible = visible_centroid(cube, 0.04, eye, rot)
        assert visible[0] == inside
        if inside:
            assert centre[0, 1] > 1.1 and np.all((0.9 < uv) & (uv < 1.0))  # the visible corner
            assert not surrol_out_of_view(uv).any()
        else:
            np.testing.assert_allclose(uv, centre)  # SurRoL's fall-back: the projection


def test_surrol_termination_waits_for_the_last_visible_pixel():
    """Zero action: the projected-centre rule ends an episode no later than SurRoL's."""
    seeds = np.arange(40) + 2_000_000
    lengths = {}
    for termination in ("centre", "surrol"):
        sim = BatchedActiveTrack(len(seeds), TaskConfig(trajectory="spline",
                                                        termination=termination))
        sim.reset(seeds)
        n = np.zeros(len(seeds), dtype=int)
        while sim.active.any():
            running = sim.active.copy()
            *_, state = sim.step(np.zeros((len(seeds), 3)))
            n += running
            if termination == "surrol":  # never ends while the cube is partly in view
                ended = running & ~sim.active & (sim.t < 500)
                assert not (ended & state["in_view"]).any()
        lengths[termination] = n
    assert (lengths["surrol"] >= lengths["centre"]).all()
    assert (lengths["surrol"] > lengths["centre"]).any()


def test_surrol_oracle_matches_its_definition():
    rng = np.random.default_rng(0)
    obs = np.zeros((50, 10), dtype=np.float32)
    obs[:, 7:9] = rng.uniform(-1, 1, (50, 2))
    obs[:, 9] = rng.uniform(-0.5, 0.5, 50)
    actions = surrol_oracle_action(obs, AUTHORS)
    for o, a in zip(obs, actions, strict=True):
        e = 256.0 * o[7:9].astype(np.float64)
        lmat = np.array([[-SURROL_FOCAL, 0.0, e[0]], [0.0, -SURROL_FOCAL, e[1]]])
        want = 0.5 * np.linalg.pinv(lmat) @ e / 0.01
        want /= max(1.0, np.abs(want).max())
        np.testing.assert_allclose(a, want, rtol=1e-5, atol=1e-6)
    # deadband: ||e|| < 8 and |w_z| < 0.1
    still = np.zeros((2, 10), dtype=np.float32)
    still[:, 7:9] = 7.0 / 256 / np.sqrt(2)
    still[1, 9] = 0.2
    out = surrol_oracle_action(still, AUTHORS)
    assert np.all(out[0] == 0) and np.any(out[1] != 0)
    # it drives the image point to the centre: a target on the right pans right (u falls)
    assert actions[obs[:, 7] > 0.3, 0].max() < 0


def test_surrol_observation_layout_and_space():
    e = activetrack.ActiveTrackEnv(task=AUTHORS)
    assert e.observation_space.shape == (10,)
    obs, _ = e.reset(seed=2_000_000)
    assert e.observation_space.contains(obs)
    np.testing.assert_allclose(obs[:3], [0.0, 0.0, -0.0207], atol=1e-6)  # tip in the RCM frame
    np.testing.assert_allclose(np.abs(obs[3:6]), [np.pi, 0.0, 0.0], atol=1e-6)
    assert obs[6] == 1.0 and obs[9] == 0.0  # in view, w_z = 0 after the reset
    obs, *_ = e.step(np.array([1.0, 0.0, 0.0], dtype=np.float32))
    assert abs(obs[9]) == 0.0  # lagged: w_z of the pre-motion pose
    obs, *_ = e.step(np.array([1.0, 0.0, 0.0], dtype=np.float32))
    assert abs(obs[9]) > 0.0
    assert gym.make(activetrack.ENV_ID, task=AUTHORS).observation_space.shape == (10,)


def test_surrol_roll_correction_and_oracle_damping():
    sim = BatchedActiveTrack(1, TaskConfig(roll="surrol", reward="surrol"))
    sim.reset(np.array([2_000_000]))
    sim.joints[0, 3] = 0.3  # a roll offset: dz = -0.3 at yaw 0
    dz = []
    for _ in range(4):
        sim.step(np.zeros((1, 3)))
        dz.append(geo.surrol_dz(geo.camera_rotation(sim.joints))[0])
    ratios = np.array(dz[1:]) / np.array(dz[:-1])
    np.testing.assert_allclose(ratios, -0.25, atol=1e-6)  # overshoot that decays, as SurRoL
    # the same step with the oracle acting: w_z is damped by exp(-0.1 * 256 * ||(u, v)||)
    plain, damped = (BatchedActiveTrack(1, TaskConfig(reward="surrol")) for _ in range(2))
    for sim in (plain, damped):
        sim.reset(np.array([2_000_001]))
        sim.joints[0, 3] = 0.2
        sim.observe()
    point = damped.observe()["point"][0]
    plain.step(np.zeros((1, 3)))
    damped.step(np.zeros((1, 3)), oracle=np.array([True]))
    np.testing.assert_allclose(damped.wz, plain.wz * np.exp(-0.1 * 256 * np.linalg.norm(point)))


def test_authors_task_oracle_and_trivial_policies():
    from env.modes import trivial_rollout

    seeds = np.arange(8) + 2_000_000
    expert = trivial_rollout(AUTHORS, "expert", seeds)
    zero = trivial_rollout(AUTHORS, "zero", seeds)
    assert (expert["lengths"] == 500).all() and (expert["surrol"] / 500).mean() > 0.95
    assert (zero["surrol"] / 500).mean() < 0.85


def test_options_travel_with_the_dataset(tmp_path):
    from baselines.config import RunSettings
    from env.collect import collect
    from iql.task import resolve_task, task_to_dict

    task = TaskConfig(trajectory="authors_square", reward="surrol", expert="surrol",
                      observation="surrol", roll="surrol", termination="surrol", max_steps=20)
    collect(tmp_path, 0, 2, 3, task)
    side = json.loads((tmp_path / "experts.json").read_text())
    assert {k: side["task"][k] for k in TASK_OPTIONS} == task.options()
    assert side["observation_names"][-1] == "wz"
    data = np.load(tmp_path / "unlabeled.npz")
    assert data["observations"].shape[1] == 10
    found, source = resolve_task(tmp_path / "unlabeled.npz", None)
    assert found == task and source == "dataset"
    # a default task's settings hold no later field: runs stored before stay comparable
    assert set(task_to_dict(TaskConfig())) == {
        "trajectory", "max_steps", "square", "spline", "cube_height", "cube_side",
        "pan_tilt_rate", "insertion_rate", "roll_gain", "view_limit", "misorientation_weight",
        "n_distractors", "distractor_clearance", "path_clearance", "distractor_area"}
    run = RunSettings(trajectory="authors_square", reward="surrol", observation="surrol")
    assert run.task().options()["observation"] == "surrol"


def test_expert_policy_marks_oracle_actions():
    assert ExpertPolicy(AUTHORS).oracle_called and not ExpertPolicy(TaskConfig()).oracle_called


def test_cli_task_options_are_checked(capsys):
    from env.cli import main

    assert main(["collect", "--out", "x", "--reward", "mine"]) == 2
    assert main(["trivial", "--out", "x", "--episodes", "50"]) == 2
    assert "error:" in capsys.readouterr().err


def test_evaluations_report_the_other_reward_scale():
    from baselines.reference import reference_record
    from env.evaluation import rollout_batch
    from env.modes import trivial_rollout

    seeds = np.arange(4) + 2_000_000
    zero = lambda obs: np.zeros((*obs.shape[:-1], 3), dtype=np.float32)  # noqa: E731
    result = rollout_batch(zero, seeds[None], task=AUTHORS)
    both = trivial_rollout(AUTHORS, "zero", seeds)
    np.testing.assert_allclose(result.returns[0], both["surrol"])
    np.testing.assert_allclose(result.other_returns["paper"][0], both["paper"])
    assert rollout_batch(zero, seeds[None]).other_returns == {}  # today's task: one scale
    record = reference_record("expert", 0, 2, TaskConfig(trajectory="authors_square",
                                                         reward="surrol", max_steps=30))
    assert len(record["normalized_returns_paper"]) == 2
    assert "normalized_returns_paper" not in reference_record("zero", 0, 2,
                                                              TaskConfig(max_steps=30))
