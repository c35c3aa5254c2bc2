"""A dataset round-trips through Minari, and the recovered environment is its task."""

from __future__ import annotations

import numpy as np
import pytest

from contract.dataset import episode_slices, load
from env.collect import collect
from env.minari_export import export, main, minari_id
from env.task import TaskConfig

minari = pytest.importorskip("minari")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("minari")
    data = tmp_path_factory.mktemp("data")
    collect(data, seed=3, n_experts=2, n_unlabeled=3, task=TaskConfig(trajectory="spline"),
            mixture="low-v1")
    export(data, "activetrack/spline-low-v1", root)
    return data, root


def test_round_trip_keeps_every_transition(exported, monkeypatch):
    data, root = exported
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    for part, file in (("expert", "experts.npz"), ("unlabeled", "unlabeled.npz")):
        arrays = load(data / file)
        dataset = minari.load_dataset(minari_id("activetrack/spline-low-v1", part))
        episodes = list(dataset.iterate_episodes())
        slices = episode_slices(arrays["episode_ids"])
        assert len(episodes) == len(slices) == dataset.total_episodes
        for ep, s in zip(episodes, slices, strict=True):
            np.testing.assert_array_equal(ep.observations[:-1], arrays["observations"][s])
            np.testing.assert_array_equal(ep.observations[-1], arrays["next_observations"][s][-1])
            np.testing.assert_array_equal(ep.actions, arrays["actions"][s])
            np.testing.assert_allclose(ep.rewards, arrays["env_rewards"][s])
            np.testing.assert_array_equal(ep.terminations, arrays["terminals"][s])
            np.testing.assert_array_equal(ep.truncations, arrays["timeouts"][s])


def test_recovered_environment_replays_an_episode(exported, monkeypatch):
    data, root = exported
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    dataset = minari.load_dataset("activetrack/spline-low/unlabeled-v1")
    env = dataset.recover_environment()
    assert env.unwrapped.task.trajectory == "spline"
    arrays = load(data / "unlabeled.npz")
    episode = next(dataset.iterate_episodes())
    obs, _ = env.reset(seed=int(arrays["episode_seeds"][0]))
    np.testing.assert_allclose(obs, episode.observations[0], atol=1e-6)
    for t in range(5):
        obs, reward, *_ = env.step(episode.actions[t])
        np.testing.assert_allclose(obs, episode.observations[t + 1], atol=1e-5)
        assert reward == pytest.approx(episode.rewards[t], abs=1e-5)


def test_bad_name_and_missing_data_are_one_line_errors(tmp_path, capsys):
    assert main(["--data", str(tmp_path), "--name", "NoVersion", "--out", str(tmp_path)]) == 2
    assert main(["--data", str(tmp_path / "nope"), "--name", "a/b-v1",
                 "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error: ") for line in err)


def test_a_relative_root_works(tmp_path, monkeypatch, exported):
    data, _ = exported
    monkeypatch.chdir(tmp_path)
    paths = export(data, "activetrack/spline-low-v1", "relative/root")
    assert (tmp_path / "relative/root/activetrack/spline-low/unlabeled-v1/data/metadata.json"
            ).is_file()
    assert set(paths) == {"expert", "unlabeled"}
