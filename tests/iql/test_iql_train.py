"""The training loop: records, paths, checkpoints and resume after a kill."""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest

from infra.run import RunInUse, writer_lock
from iql import checkpoint, learner, train
from iql import data as data_mod
from iql.config import BCConfig
from tests.iql.helpers import fake_backend, synthetic_arrays, tiny_config, train_tiny

SEEDS = [0, 1, 2]

def _data(rewards="labels"):
    return data_mod.prepare(synthetic_arrays(), rewards, 1000.0)


def _strip(records):
    return [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")} for r in records]


def _params(out, cfg, data):
    template = learner.init_states(cfg.setup, SEEDS, data.obs_dim, data.act_dim)
    return checkpoint.load(out / train.CHECKPOINT_FILE, template)


def test_records_and_paths(tmp_path):
    cfg = tiny_config()
    data = _data()
    summary = train_tiny(cfg, data, SEEDS, tmp_path / "run", fake_backend(), progress=False)
    records = train.read_records(tmp_path / "run")
    assert [(r["step"], r["seed"]) for r in records] == [
        (s, k) for s in cfg.eval_steps() for k in SEEDS]
    assert cfg.eval_steps() == (0, 20, 40)
    for r in records:
        assert r["method"] == "iql" and "variant" not in r
        assert len(r["returns"]) == len(r["lengths"]) == len(r["normalized_returns"]) == 2
        np.testing.assert_allclose(r["normalized_returns"], np.array(r["returns"]) / 5)
        assert r["wall_s"] >= 0
        assert set(r["losses"]) == (set() if r["step"] == 0 else
                                    {"v_loss", "q_loss", "actor_loss", "adv_mean", "weight_mean"})
    # evaluation seeds are held out and differ between training seeds, equal across steps
    with_paths = [r for r in records if "paths_file" in r]
    assert sorted({r["step"] for r in with_paths}) == list(cfg.path_steps()) == [20, 40]
    with np.load(tmp_path / "run" / with_paths[0]["paths_file"]) as f:
        assert set(f.files) == {f"seed{k}_ep0_{n}" for k in SEEDS for n in ("cube_xy", "aim_xy")}
        assert f["seed1_ep0_aim_xy"].shape == (5, 2)
    assert summary["final_step"] == 40 and set(summary["final_normalized_return"]) == set(SEEDS)
    # seeds' runs are distinct
    finals = [r["returns"] for r in records if r["step"] == 40]
    assert finals[0] != finals[1]


def test_resume_after_kill_equals_uninterrupted_run(tmp_path):
    cfg = tiny_config(eval_every=10)  # evaluations at 0, 10, 20, 30, 40
    data = _data()
    full = tmp_path / "full"
    train_tiny(cfg, data, SEEDS, full, fake_backend(), progress=False)

    part = tmp_path / "part"
    with pytest.raises(KeyboardInterrupt):  # killed during the evaluation at step 30
        train_tiny(cfg, data, SEEDS, part, fake_backend(fail_at_call=4), progress=False)
    assert max(r["step"] for r in train.read_records(part)) == 20
    # a record written after the last checkpoint (a kill between the two) is dropped
    with (part / train.RECORDS_FILE).open("a") as f:
        f.write(json.dumps({"step": 999}) + "\n")
    train_tiny(cfg, data, SEEDS, part, fake_backend(), progress=False)

    assert _strip(train.read_records(part)) == _strip(train.read_records(full))
    (a, meta_a), (b, meta_b) = _params(full, cfg, data), _params(part, cfg, data)
    assert meta_a["step"] == meta_b["step"] == 40
    import jax

    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)
    # rerunning a finished run changes nothing
    before = (part / train.RECORDS_FILE).read_text()
    train_tiny(cfg, data, SEEDS, part, fake_backend(fail_at_call=1), progress=False)
    assert (part / train.RECORDS_FILE).read_text() == before


def test_refuses_foreign_or_different_run_folders(tmp_path):
    cfg = tiny_config()
    data = _data()
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("x")
    with pytest.raises(ValueError, match="not empty"):
        train_tiny(cfg, data, SEEDS, tmp_path / "other", fake_backend(), progress=False)
    train_tiny(cfg, data, SEEDS, tmp_path / "run", fake_backend(), progress=False)
    with pytest.raises(ValueError, match=r"other settings \(differing: seeds\)"):
        train_tiny(cfg, data, [0, 1], tmp_path / "run", fake_backend(), progress=False)


def test_bc_runs_without_rewards(tmp_path):
    cfg = tiny_config(learner="bc", steps=20)
    train_tiny(cfg, _data("none"), [5], tmp_path / "bc", fake_backend(), progress=False)
    records = train.read_records(tmp_path / "bc")
    assert {r["method"] for r in records} == {"bc"}
    assert set(records[-1]["losses"]) == {"actor_loss"}


def test_a_second_process_cannot_train_in_the_same_folder(tmp_path):
    cfg = tiny_config(steps=20)
    out = tmp_path / "run"
    out.mkdir()
    with writer_lock(out / train.LOCK_FILE):  # as another process would hold it
        with pytest.raises(RunInUse, match=f"run folder {out} is in use by pid {os.getpid()}"):
            train_tiny(cfg, _data(), [0], out, fake_backend(), progress=False)
    assert sorted(p.name for p in out.iterdir()) == [train.LOCK_FILE]
    train_tiny(cfg, _data(), [0], out, fake_backend(), progress=False)


def test_kill_before_the_first_checkpoint_restarts_cleanly(tmp_path):
    cfg = tiny_config(steps=20)
    with pytest.raises(KeyboardInterrupt):
        train_tiny(cfg, _data(), [0], tmp_path / "a", fake_backend(fail_at_call=1),
                    progress=False)
    train_tiny(cfg, _data(), [0], tmp_path / "a", fake_backend(), progress=False)
    train_tiny(cfg, _data(), [0], tmp_path / "b", fake_backend(), progress=False)
    assert _strip(train.read_records(tmp_path / "a")) == _strip(train.read_records(tmp_path / "b"))


def test_settings_name_the_learner_and_its_reward_source_apart(tmp_path):
    cfg = tiny_config(learner="bc", steps=20)
    out = tmp_path / "run"
    train_tiny(cfg, _data("none"), [0], out, fake_backend(), progress=False)
    settings = json.loads((out / train.SETTINGS_FILE).read_text())
    assert (settings["learner"], settings["rewards"]) == ("bc", "none")
    assert "variant" not in settings
    assert set(settings["hyperparameters"]) == {f.name for f in dataclasses.fields(BCConfig)}
    # the same data and learner on another reward source is another run: refused
    other = train.run_settings("bc", "labels", cfg.hp, cfg.run, [0], _data("none"))
    with pytest.raises(ValueError, match="differing: rewards"):
        train.run_status(out, other)
    longer = tiny_config(learner="bc", steps=30)
    with pytest.raises(ValueError, match=r"differing: run\.steps"):
        train_tiny(longer, _data("none"), [0], out, fake_backend(), progress=False)


def test_overlapped_evaluation_writes_what_the_sequential_one_does(tmp_path):
    cfg = tiny_config(eval_every=10)
    data = _data()
    train_tiny(cfg, data, SEEDS, tmp_path / "seq", fake_backend(), progress=False,
               overlap_eval=False)
    train_tiny(cfg, data, SEEDS, tmp_path / "par", fake_backend(), progress=False,
               overlap_eval=True)
    assert _strip(train.read_records(tmp_path / "par")) == _strip(
        train.read_records(tmp_path / "seq"))
    (a, meta_a), (b, meta_b) = _params(tmp_path / "seq", cfg, data), _params(tmp_path / "par",
                                                                             cfg, data)
    assert meta_a["step"] == meta_b["step"] == 40
    import jax

    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)
    assert sorted(os.listdir(tmp_path / "par" / "paths")) == sorted(
        os.listdir(tmp_path / "seq" / "paths"))


def test_a_failed_overlapped_evaluation_stops_the_run_and_it_resumes(tmp_path):
    cfg = tiny_config(eval_every=10)
    data = _data()
    part = tmp_path / "part"
    with pytest.raises(KeyboardInterrupt):  # the evaluation at step 30 fails in its thread
        train_tiny(cfg, data, SEEDS, part, fake_backend(fail_at_call=4), progress=False,
                   overlap_eval=True)
    assert max(r["step"] for r in train.read_records(part)) == 20
    assert checkpoint.read_meta(part / train.CHECKPOINT_FILE)["step"] == 20
    train_tiny(cfg, data, SEEDS, part, fake_backend(), progress=False, overlap_eval=True)
    train_tiny(cfg, data, SEEDS, tmp_path / "full", fake_backend(), progress=False)
    assert _strip(train.read_records(part)) == _strip(train.read_records(tmp_path / "full"))


def test_a_run_stopped_at_a_step_resumes_to_the_same_end(tmp_path):
    """stop_at: the run stays partial at that evaluation, a second call with an earlier stop
    touches nothing, and resuming finishes it as if it had never stopped."""
    cfg, data = tiny_config(), _data()
    whole = train_tiny(cfg, data, SEEDS, tmp_path / "whole", fake_backend(), progress=False)
    out = tmp_path / "cut"
    half = train_tiny(cfg, data, SEEDS, out, fake_backend(), progress=False, stop_at=20)
    assert half["final_step"] == 20
    settings = train.run_settings(cfg.learner, cfg.rewards, cfg.hp, cfg.run, SEEDS, data)
    assert train.run_status(out, settings) == "partial"
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".lock"}
    train_tiny(cfg, data, SEEDS, out, fake_backend(), progress=False, stop_at=20)
    assert {p: p.read_bytes() for p in before} == before
    with pytest.raises(ValueError, match="not an evaluation step"):
        train_tiny(cfg, data, SEEDS, out, fake_backend(), progress=False, stop_at=30)
    done = train_tiny(cfg, data, SEEDS, out, fake_backend(), progress=False)
    assert _strip(train.read_records(out)) == _strip(train.read_records(tmp_path / "whole"))
    assert done["final_normalized_return"] == whole["final_normalized_return"]


def test_final_evaluation_of_the_finished_policy(tmp_path):
    """With final_episodes, a finished run evaluates its last policy once more on episodes of
    its own (none a periodic evaluation uses), into results.final.jsonl; a finished run
    whose file is missing writes it on the next call, the same; without it the settings
    are what they were."""
    from env.seeds import evaluation_seeds, final_seeds
    from iql.train import FINAL_FILE

    cfg = tiny_config(final_episodes=4)
    data, out = _data(), tmp_path / "run"
    seen: list = []
    backend = fake_backend()
    rollout = backend.rollout_batch

    def spy(policy, episode_seeds, **kw):
        seen.append(np.asarray(episode_seeds))
        return rollout(policy, episode_seeds, **kw)

    backend = dataclasses.replace(backend, rollout_batch=spy)
    train_tiny(cfg, data, SEEDS, out, backend, progress=False)
    final = train.Records(out / FINAL_FILE).read()
    assert [(r["seed"], r["step"], len(r["lengths"])) for r in final] == [
        (s, 40, 4) for s in SEEDS]
    assert np.array_equal(seen[-1], np.stack([final_seeds(s, 4) for s in SEEDS]))
    assert not set(seen[-1].ravel()) & set(np.concatenate(
        [evaluation_seeds(s, 2) for s in SEEDS]))
    written = (out / FINAL_FILE).read_bytes()
    (out / FINAL_FILE).unlink()
    train_tiny(cfg, data, SEEDS, out, fake_backend(), progress=False)
    assert _strip(train.Records(out / FINAL_FILE).read()) == _strip(final)
    assert len(written) > 0
    assert "final_episodes" in train.read_run_settings(out)["run"]
    plain = tmp_path / "plain"
    train_tiny(tiny_config(), data, SEEDS, plain, fake_backend(), progress=False)
    assert "final_episodes" not in train.read_run_settings(plain)["run"]
    assert not (plain / FINAL_FILE).exists()
