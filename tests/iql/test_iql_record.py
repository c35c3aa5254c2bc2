"""Kept policies: which steps, reloading them exactly, and recording them with rerun."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

from iql import checkpoint, learner, record, train
from iql import data as data_mod
from iql.cli import main
from tests.conftest import requires_render
from tests.iql.helpers import fake_backend, synthetic_arrays, tiny_config, train_tiny

SEEDS = [0, 3]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "run"
    data = data_mod.prepare(synthetic_arrays(), "labels", 1000.0)
    train_tiny(tiny_config(), data, SEEDS, out, fake_backend(), progress=False)
    return out


def test_policies_are_kept_at_the_path_steps(run):
    assert record.policy_steps(run) == list(tiny_config().path_steps()) == [20, 40]


def test_kept_final_policy_equals_the_final_checkpoint(run):
    cfg = tiny_config()
    actors, seeds, settings = record.load_actors(run, 40)
    assert seeds == SEEDS
    assert settings["hyperparameters"] == json.loads(json.dumps(cfg.hp.to_dict()))
    assert settings["run"] == json.loads(json.dumps(cfg.run.to_dict()))
    template = learner.init_states(cfg.setup, SEEDS, 15, 3)
    final, _ = checkpoint.load(run / train.CHECKPOINT_FILE, template)
    for a, b in zip(jax.tree_util.tree_leaves(actors), jax.tree_util.tree_leaves(final.actor),
                    strict=True):
        np.testing.assert_array_equal(a, b)


def test_single_policy_matches_the_vectorised_policy(run):
    actors, seeds, _ = record.load_actors(run, 20)
    obs = np.random.default_rng(0).normal(size=(len(seeds), 4, 15)).astype(np.float32)
    batched = np.asarray(learner.make_policy_fn(True)(actors, obs))
    for i in range(len(seeds)):
        policy = record.single_policy(actors, i)
        for j in range(4):
            np.testing.assert_allclose(policy(obs[i, j]), batched[i, j], atol=1e-6)
    # the two kept steps hold different parameters
    later, _, _ = record.load_actors(run, 40)
    assert not np.allclose(record.single_policy(later, 0)(obs[0, 0]),
                           record.single_policy(actors, 0)(obs[0, 0]))


@pytest.mark.parametrize("argv, message, code", [
    (["--seed", "1"], "seed 1 is not one of the run's seeds", 1),  # checked against the run
    (["--episodes", "0"], "--episodes must be in", 2),
    (["--seed", "-1"], "seed must be in [0, 999]", 2),
    (["--image-size", "1" + "0" * 30], "--image-size must be in [16, 1024]", 2),
])
def test_record_cli_rejects_bad_arguments(run, tmp_path, capsys, argv, message, code):
    out = tmp_path / "rrd"
    assert main(["record", "--run", str(run), "--out-dir", str(out), *argv]) == code
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not out.exists() or not any(out.iterdir())


def test_record_cli_rejects_a_folder_without_a_run(tmp_path, capsys):
    assert main(["record", "--run", str(tmp_path), "--out-dir", str(tmp_path / "o")]) == 2
    assert "not an IQL run folder" in capsys.readouterr().err


def test_load_actors_names_the_kept_steps(run):
    with pytest.raises(ValueError, match=r"kept: \[20, 40\]"):
        record.load_actors(run, 30)


@pytest.mark.slow
@requires_render
def test_record_run_writes_one_file_per_step_and_episode(run, tmp_path):
    written = record.record_run(run, tmp_path, seed=3, episodes=1, image_size=32)
    assert [p.name for p in written] == ["step_00000020_seed3_ep0.rrd",
                                         "step_00000040_seed3_ep0.rrd"]
    assert all(p.stat().st_size > 10_000 for p in written)
    assert sorted(p.name for p in tmp_path.iterdir()) == [p.name for p in written]  # no temps
