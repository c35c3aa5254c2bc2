"""The data set's task travels with it: `iql train` evaluates on the task recorded in the
data set's sidecar (following a labelled set's link to its source) and records it."""

from __future__ import annotations

import dataclasses
import json

import pytest

from env.collect import collect
from env.task import TaskConfig
from iql import cli
from iql import train as train_mod
from iql.task import dataset_task, resolve_task, task_from_dict, task_to_dict
from otr import cli as otr_cli
from tests.iql.helpers import fake_backend, synthetic_arrays, write_npz

SPLINE = TaskConfig(trajectory="spline", max_steps=10)


@pytest.fixture(scope="module")
def spline_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("spline")
    paths = collect(out, seed=0, n_experts=1, n_unlabeled=2, task=SPLINE)
    labelled = out / "labels.npz"
    assert otr_cli.main(["label", "--experts", str(paths["experts"]), "--dataset",
                         str(paths["unlabeled"]), "--out", str(labelled)]) == 0
    return out


def test_task_round_trips_through_json():
    assert task_from_dict(json.loads(json.dumps(task_to_dict(SPLINE)))) == SPLINE
    with pytest.raises(ValueError, match="unknown task field"):
        task_from_dict({**task_to_dict(SPLINE), "gravity": 9.8})


def test_sidecar_task_is_found_also_through_the_label_link(spline_data):
    assert task_from_dict(dataset_task(spline_data / "unlabeled.npz")) == SPLINE
    assert "task" not in json.loads((spline_data / "labels.json").read_text())
    assert task_from_dict(dataset_task(spline_data / "labels.npz")) == SPLINE
    assert resolve_task(spline_data / "labels.npz", None) == (SPLINE, "dataset")
    subset = write_npz(spline_data / "subset.npz", synthetic_arrays(n_episodes=2, length=3))
    (spline_data / "subset.json").write_text(json.dumps({"source": "labels.npz"}))
    assert task_from_dict(dataset_task(subset)) == SPLINE  # env subset's link, relative
    with pytest.raises(ValueError, match="contradicts the data set"):
        resolve_task(spline_data / "labels.npz", "square")


def test_without_a_sidecar_the_default_or_the_option_is_used(tmp_path):
    path = write_npz(tmp_path / "d.npz", synthetic_arrays(n_episodes=2, length=3))
    assert resolve_task(path, None) == (TaskConfig(), "default")
    assert resolve_task(path, "spline") == (TaskConfig(trajectory="spline"), "option")


class TaskSpy:
    """The fake evaluation, remembering the task of every rollout."""

    def __init__(self) -> None:
        self.backend = fake_backend()
        self.tasks: list = []
        rollout = self.backend.rollout_batch

        def spy(policy, seeds, *, keep_paths=0, task=None):
            self.tasks.append(task)
            return rollout(policy, seeds, keep_paths=keep_paths, task=task)

        self.backend = dataclasses.replace(self.backend, rollout_batch=spy)


def test_iql_train_evaluates_on_the_datasets_task(spline_data, tmp_path, monkeypatch, capfd):
    spy = TaskSpy()
    monkeypatch.setattr(train_mod, "env_backend", lambda: spy.backend)
    out = tmp_path / "run"
    argv = ["train", "--dataset", str(spline_data / "labels.npz"), "--seeds", "0",
            "--steps", "10", "--eval-every", "10", "--eval-episodes", "1", "--hidden", "8",
            "--batch-size", "8", "--updates-per-call", "10", "--fast-compile", "--no-progress",
            "--out", str(out)]
    assert cli.main(argv) == 0
    assert spy.tasks == [SPLINE, SPLINE]
    settings = json.loads((out / "settings.json").read_text())
    assert task_from_dict(settings["task"]) == SPLINE
    capfd.readouterr()
    assert cli.main([*argv, "--trajectory", "square"]) == 1
    err = capfd.readouterr().err.strip()
    assert "contradicts the data set" in err and "\n" not in err
