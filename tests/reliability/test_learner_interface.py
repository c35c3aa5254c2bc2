"""A new offline learner is one class implementing infra.learner.OfflineLearner: a test-only
learner (numpy, no JAX) trained through the shared lifecycle of iql.train gets records,
checkpoints, resume and the divergence check without any code of its own."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from infra.cli import check_fields
from infra.jsonl import read_jsonl
from infra.learner import LearnerSpec, OfflineLearner
from infra.run import Diverged
from iql import cli as iql_cli
from iql import data as data_mod
from iql import train
from iql.config import BCConfig, IQLConfig, RunSettings
from iql.registry import LEARNERS
from tests.iql.helpers import fake_backend, synthetic_arrays, write_npz

SEEDS = [0, 3]


@dataclass(frozen=True)
class MeanConfig:
    """Hyper-parameters of the test learner."""

    rate: float = field(default=0.1, metadata={"help": "step size", "low": 0.0, "high": 1.0})
    poison_at: int = field(default=-1, metadata={"help": "NaN actions from this step",
                                                 "low": -1, "high": 10**6})

    def __post_init__(self) -> None:
        check_fields(self)


class MeanActionLearner:
    """Moves a per-seed action towards the data set's mean action; acts with it everywhere."""

    name = "mean-action"

    def __init__(self, hp: MeanConfig, steps: int, fast_compile: bool = False) -> None:
        self.hp = hp

    def init(self, seeds, obs_dim, act_dim):
        start = np.stack([np.random.default_rng(s).uniform(-1, 1, act_dim) for s in seeds])
        return {"action": start.astype(np.float32), "step": np.zeros(len(seeds), np.int32)}

    def train(self, state, data, n_updates):
        target = np.asarray(data.actions).mean(axis=0)
        action = state["action"].copy()
        for _ in range(n_updates):
            action += np.float32(self.hp.rate) * (target - action)
        gap = np.abs(action - target).mean(axis=1)
        return {"action": action, "step": state["step"] + n_updates}, {"gap": gap}

    def step(self, state):
        return int(state["step"][0])

    def policy(self, state):
        poisoned = 0 <= self.hp.poison_at <= self.step(state)

        def act(obs):
            actions = np.broadcast_to(state["action"][:, None, :],
                                      (*obs.shape[:-1], state["action"].shape[-1])).copy()
            return actions * np.nan if poisoned else actions

        return act

    def policy_params(self, state):
        return {"action": state["action"]}

    def to_checkpoint(self, state):
        return {k: np.asarray(v) for k, v in state.items()}

    def from_checkpoint(self, tree):
        return {k: np.asarray(v) for k, v in tree.items()}


REGISTRY = {**LEARNERS,
            "mean-action": LearnerSpec(MeanConfig, MeanActionLearner, ("none",))}


def _fit(out: Path, hp: MeanConfig, run: RunSettings, backend=None) -> dict:
    data = data_mod.prepare(synthetic_arrays(), "none", 1000.0)
    fit = REGISTRY["mean-action"].make(hp, run.steps)
    settings = train.run_settings("mean-action", "none", hp, run, SEEDS, data)
    return train.train_learner(fit, run, data, SEEDS, out, backend or fake_backend(), settings,
                               progress=False)


RUN = RunSettings(steps=30, eval_every=10, eval_episodes=2, keep_paths=1, updates_per_call=4)


def test_registry_rows_implement_the_protocol():
    for name, spec in REGISTRY.items():
        hp = spec.config()
        assert isinstance(spec.make(hp, 10), OfflineLearner), name
    assert REGISTRY["iql"].config is IQLConfig and REGISTRY["bc"].config is BCConfig


def test_a_new_learner_trains_through_the_shared_lifecycle(tmp_path):
    summary = _fit(tmp_path / "run", MeanConfig(), RUN)
    records = train.read_records(tmp_path / "run")
    assert [(r["step"], r["seed"]) for r in records] == [
        (s, k) for s in RUN.eval_steps() for k in SEEDS]
    assert {r["method"] for r in records} == {"mean-action"}
    assert set(records[-1]["losses"]) == {"gap"}
    gaps = [r["losses"]["gap"] for r in records if r["seed"] == 0 and r["step"] > 0]
    assert gaps == sorted(gaps, reverse=True)  # it learns
    assert summary["final_step"] == 30
    assert sorted(p.name for p in (tmp_path / "run" / "policies").iterdir()) == [
        f"step_{s:08d}.npz" for s in RUN.path_steps()]
    assert (tmp_path / "run" / "provenance.json").is_file()


def test_resume_of_the_new_learner_equals_an_uninterrupted_run(tmp_path):
    _fit(tmp_path / "whole", MeanConfig(), RUN)
    with pytest.raises(KeyboardInterrupt):
        _fit(tmp_path / "cut", MeanConfig(), RUN, fake_backend(fail_at_call=3))
    _fit(tmp_path / "cut", MeanConfig(), RUN)

    def strip(rs):
        return [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")} for r in rs]

    assert strip(train.read_records(tmp_path / "cut")) == strip(
        train.read_records(tmp_path / "whole"))


def test_non_finite_actions_stop_the_run_with_valid_records(tmp_path):
    with pytest.raises(Diverged, match="by step 20: the policy returned 12 non-finite"):
        _fit(tmp_path / "run", MeanConfig(poison_at=20), RUN)
    records = read_jsonl(tmp_path / "run" / train.RECORDS_FILE)
    assert [r["step"] for r in records] == [0, 0, 10, 10]


def test_other_hyperparameters_are_refused_on_resume(tmp_path):
    _fit(tmp_path / "run", MeanConfig(), RUN)
    with pytest.raises(ValueError, match=r"differing: hyperparameters\.rate"):
        _fit(tmp_path / "run", MeanConfig(rate=0.2), RUN)


def test_one_registry_row_makes_a_command_line_learner(tmp_path, monkeypatch):
    monkeypatch.setitem(LEARNERS, "mean-action", REGISTRY["mean-action"])
    monkeypatch.setattr(train, "env_backend", fake_backend)
    dataset = write_npz(tmp_path / "d.npz", synthetic_arrays(n_episodes=2, length=5))
    out = tmp_path / "run"
    argv = ["train", "--dataset", str(dataset), "--learner", "mean-action", "--seeds", "0-1",
            "--steps", "8", "--eval-every", "4", "--eval-episodes", "1", "--rate", "0.5",
            "--no-progress", "--out", str(out)]
    assert iql_cli.main(argv) == 0
    records = train.read_records(out)
    assert {r["method"] for r in records} == {"mean-action"} and len(records) == 6
    settings = json.loads((out / "settings.json").read_text())
    assert (settings["learner"], settings["rewards"]) == ("mean-action", "none")
    assert settings["hyperparameters"] == {"rate": 0.5, "poison_at": -1}
    assert iql_cli.main([*argv[:-2], "--rate", "nan", "--out", str(tmp_path / "x")]) == 2


def test_check_confirms_a_committed_run_and_refuses_a_changed_one(tmp_path, monkeypatch,
                                                                  capsys):
    """`iql train --check`: the folder holds this run with the records its checkpoint names;
    writes nothing and trains nothing."""
    monkeypatch.setitem(LEARNERS, "mean-action", REGISTRY["mean-action"])
    monkeypatch.setattr(train, "env_backend", fake_backend)
    dataset = write_npz(tmp_path / "d.npz", synthetic_arrays(n_episodes=2, length=5))
    out = tmp_path / "run"
    argv = ["train", "--dataset", str(dataset), "--learner", "mean-action", "--seeds", "0-1",
            "--steps", "8", "--eval-every", "4", "--eval-episodes", "1", "--no-progress",
            "--out", str(out)]
    assert iql_cli.main([*argv, "--check"]) == 0  # nothing there yet
    assert "new at step 0 of 8" in capsys.readouterr().out and not out.exists()
    assert iql_cli.main([*argv, "--stop-at", "4"]) == 0
    capsys.readouterr()
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".lock"}
    assert iql_cli.main([*argv, "--check"]) == 0
    assert "partial at step 4 of 8" in capsys.readouterr().out
    assert {p: p.read_bytes() for p in before} == before
    assert iql_cli.main([*argv[:-2], "--rate", "0.2", "--out", str(out), "--check"]) == 1
    assert "differing: hyperparameters.rate" in capsys.readouterr().err
    records = out / "results.jsonl"
    records.write_text(records.read_text().replace('"seed": 1', '"seed": 7', 1))
    assert iql_cli.main([*argv, "--check"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "results.jsonl" in err[0]
