"""Constant labels, label diagnostics and `python -m env relabel`."""

import json

import numpy as np
import pytest

from contract.labels import constant_labels, label_diagnostics
from env.cli import main


def episodes(lengths, seed=0):
    rng = np.random.default_rng(seed)
    ids = np.repeat(np.arange(len(lengths)), lengths)
    true = rng.uniform(0.2, 1.0, ids.size)
    return ids, true


def test_constant_labels_reward_survival_only():
    ids, true = episodes([500, 500, 120, 300])
    labelled = constant_labels({"episode_ids": ids, "env_rewards": true}, 1.0)
    assert labelled["rewards"].dtype == np.float32 and np.all(labelled["rewards"] == 1.0)
    d = label_diagnostics(labelled["rewards"], true, ids)
    assert d["return_on_length_r2"] == pytest.approx(1.0)
    assert d["within_episode_spread_vs_true"] == pytest.approx(0.0, abs=1e-9)
    assert d["per_step"]["pearson"] is None and d["full_length_episodes"] == 2


def test_the_true_reward_against_itself():
    ids, true = episodes([500, 500, 120, 300])
    d = label_diagnostics(true, true, ids)
    assert d["per_step"]["pearson"] == pytest.approx(1.0)
    assert d["within_episode_spread_vs_true"] == pytest.approx(1.0)
    assert d["return_on_length_r2"] == pytest.approx(d["true_return_on_length_r2"])


def test_relabel_cli_writes_a_checked_set_and_refuses_its_input(tmp_path, capsys):
    assert main(["collect", "--out", str(tmp_path), "--experts", "1", "--unlabeled", "3"]) == 0
    capsys.readouterr()
    data, out = tmp_path / "unlabeled.npz", tmp_path / "labels-constant.npz"
    assert main(["relabel", "--data", str(data), "--constant", "1", "--out", str(data)]) == 2
    assert "would overwrite" in capsys.readouterr().err
    assert main(["relabel", "--data", str(data), "--constant", "nan", "--out", str(out)]) == 2
    capsys.readouterr()
    assert not out.exists()
    assert main(["relabel", "--data", str(data), "--constant", "1", "--out", str(out)]) == 0
    with np.load(out) as labelled, np.load(data) as source:
        assert np.all(labelled["rewards"] == 1.0)
        np.testing.assert_array_equal(labelled["env_rewards"], source["env_rewards"])
    sidecar = json.loads(out.with_suffix(".json").read_text())
    assert sidecar["constant"] == 1.0 and sidecar["diagnostics"]["reward_min"] == 1.0
    from contract import dataset

    dataset.load(out, require=("rewards",))  # the set's manifest is checked on read
