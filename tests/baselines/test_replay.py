"""`baselines replay`: a replay dataset is the training history of an online learner."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from baselines.cli import main
from baselines.training_env import TRAIN_SEED_BASE
from contract.dataset import episode_lengths, load
from env.seeds import EVAL_BASE
from infra.jsonl import read_json


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay")
    assert main(["replay", "sac", "--seed", "7", "--steps", "400", "--experts", "2",
                 "--out", str(out)]) == 0
    return out


def test_replay_dataset_follows_the_schema_and_keeps_whole_episodes(replay):
    arrays = load(replay / "unlabeled.npz", require=("env_rewards", "episode_seeds"))
    side = read_json(replay / "unlabeled.json")
    lengths = episode_lengths(arrays["episode_ids"])
    assert side["mixture_name"] == "sac-replay-v1" and side["behaviour"]["env_steps"] == 400
    assert 1 < lengths.size and lengths.sum() <= 400  # the unfinished last episode is dropped
    ends = np.flatnonzero(np.r_[arrays["episode_ids"][1:] != arrays["episode_ids"][:-1], True])
    assert np.all(arrays["terminals"][ends] | arrays["timeouts"][ends])
    assert np.all(arrays["episode_seeds"] >= TRAIN_SEED_BASE)  # disjoint from datasets/eval
    assert EVAL_BASE < TRAIN_SEED_BASE
    # consecutive steps of an episode chain: next observation = following observation
    same = arrays["episode_ids"][1:] == arrays["episode_ids"][:-1]
    np.testing.assert_array_equal(arrays["next_observations"][:-1][same],
                                  arrays["observations"][1:][same])
    experts = load(replay / "experts.npz")
    assert episode_lengths(experts["episode_ids"]).size == 2


@pytest.mark.slow
def test_same_seed_same_files(replay, tmp_path):
    assert main(["replay", "sac", "--seed", "7", "--steps", "400", "--experts", "2",
                 "--out", str(tmp_path)]) == 0
    for name in ("experts.npz", "unlabeled.npz"):
        digest = [hashlib.sha256((d / name).read_bytes()).hexdigest() for d in (replay, tmp_path)]
        assert digest[0] == digest[1]


def test_bad_arguments(tmp_path, capsys):
    assert main(["replay", "sac", "--seed", "-1", "--steps", "10", "--out", str(tmp_path)]) == 2
    (tmp_path / "file").write_text("")
    assert main(["replay", "sac", "--seed", "1", "--steps", "10",
                 "--out", str(tmp_path / "file")]) == 1
    assert main(["replay", "sac", "--seed", "1", "--steps", "3", "--out", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("error: ") for line in err)
    assert not (tmp_path / "x" / "unlabeled.npz").exists()
