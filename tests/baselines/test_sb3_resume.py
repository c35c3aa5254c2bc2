"""Interrupted runs resume from their last checkpoint and end exactly as uninterrupted ones."""

from __future__ import annotations

import dataclasses
import json

import pytest

from baselines.run_state import RunPaths, SettingsMismatch, check_runs
from baselines.sb3_runs import train_run
from infra.jsonl import read_jsonl


class Interrupted(Exception):
    pass


def interrupt_at(step: int):
    def hook(done: int) -> None:
        if done == step:
            raise Interrupted(done)

    return hook


def quiet(line: str) -> None:
    pass


@pytest.mark.parametrize("method", ["sac", "ddpg"])
def test_resumed_run_equals_uninterrupted_run(tmp_path, tiny_hp, tiny_run, without_times, method):
    hp = tiny_hp[method]  # learning_starts 30: one interruption in the warm-up, one after it
    whole = train_run(method, 0, tiny_run, tmp_path / "whole", hp, progress=quiet)
    out = tmp_path / "cut"
    paths = RunPaths.of(out, method, 0)
    with pytest.raises(Interrupted):
        train_run(method, 0, tiny_run, out, hp, progress=quiet, on_checkpoint=interrupt_at(20))
    assert check_runs(method, [0], tiny_run, out, hp) == {0: "partial"}
    with pytest.raises(Interrupted):
        train_run(method, 0, tiny_run, out, hp, progress=quiet, on_checkpoint=interrupt_at(60))
    # As if killed after committing step 60 but before appending its record, with a partial
    # line from somewhere: both are repaired from the checkpoint.
    lines = paths.records.read_text().splitlines(keepends=True)
    assert [json.loads(x)["step"] for x in lines] == [0, 20, 40, 60]
    paths.records.write_text("".join(lines[:-1]) + '{"schema": 1, "ste')
    lines_seen: list[str] = []
    resumed = train_run(method, 0, tiny_run, out, hp, progress=lines_seen.append)
    assert lines_seen[0] == f"{method} seed 0: resumed at step 60"
    cut, full = (
        read_jsonl(paths.records),
        read_jsonl(RunPaths.of(tmp_path / "whole", method, 0).records),
    )
    assert [r["step"] for r in cut] == list(tiny_run.eval_steps())
    assert without_times(cut) == without_times(full)
    assert resumed["sessions"] == 3 and whole["sessions"] == 1
    assert resumed["final_normalized_mean"] == whole["final_normalized_mean"]


def test_finished_run_is_skipped(tmp_path, tiny_hp, tiny_run):
    train_run("sac", 0, tiny_run, tmp_path, tiny_hp["sac"], progress=quiet)
    paths = RunPaths.of(tmp_path, "sac", 0)
    before = paths.records.read_bytes(), paths.summary.read_bytes()
    lines: list[str] = []
    train_run("sac", 0, tiny_run, tmp_path, tiny_hp["sac"], progress=lines.append)
    assert lines == [f"sac seed 0: finished, skipped ({paths.summary})"]
    assert (paths.records.read_bytes(), paths.summary.read_bytes()) == before


def test_other_settings_are_refused(tmp_path, tiny_hp, tiny_run):
    hp = tiny_hp["ddpg"]
    with pytest.raises(Interrupted):
        train_run("ddpg", 0, tiny_run, tmp_path, hp, progress=quiet, on_checkpoint=interrupt_at(0))
    longer = dataclasses.replace(tiny_run, steps=100)
    with pytest.raises(SettingsMismatch, match="run.steps"):
        train_run("ddpg", 0, longer, tmp_path, hp, progress=quiet)
    noisier = dataclasses.replace(hp, action_noise_sigma=0.2)
    with pytest.raises(SettingsMismatch, match="action_noise_sigma"):
        check_runs("ddpg", [0], tiny_run, tmp_path, noisier)
    stray = RunPaths.of(tmp_path, "ddpg", 1).records
    stray.write_text("{}\n")
    with pytest.raises(SettingsMismatch, match="without a checkpoint"):
        check_runs("ddpg", [1], tiny_run, tmp_path, hp)


def test_runs_without_a_settings_file_are_checked_against_their_state(tmp_path, tiny_hp, tiny_run):
    """Runs written before settings files existed carry their settings in state and summary."""
    hp = tiny_hp["sac"]
    with pytest.raises(Interrupted):
        train_run("sac", 0, tiny_run, tmp_path, hp, progress=quiet, on_checkpoint=interrupt_at(20))
    paths = RunPaths.of(tmp_path, "sac", 0)
    paths.settings.unlink()
    assert check_runs("sac", [0], tiny_run, tmp_path, hp) == {0: "partial"}
    longer = dataclasses.replace(tiny_run, steps=100)
    with pytest.raises(SettingsMismatch, match="run.steps"):
        check_runs("sac", [0], longer, tmp_path, hp)
    train_run("sac", 0, tiny_run, tmp_path, hp, progress=quiet)
    paths.settings.unlink()
    assert check_runs("sac", [0], tiny_run, tmp_path, hp) == {0: "done"}


def test_training_and_resuming_write_nothing_to_the_temporary_directory(
        tmp_path, tiny_hp, tiny_run, monkeypatch):
    import tempfile

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    out = tmp_path / "run"
    with pytest.raises(Interrupted):
        train_run("ddpg", 0, tiny_run, out, tiny_hp["ddpg"], progress=quiet,
                  on_checkpoint=interrupt_at(40))
    train_run("ddpg", 0, tiny_run, out, tiny_hp["ddpg"], progress=quiet)
    # (torch may put its own compile cache there: torchinductor_<user>)
    assert [p.name for p in scratch.iterdir() if p.name.startswith("SB3-")] == []


@pytest.mark.parametrize("method", ["sac", "ddpg"])
def test_a_run_stopped_at_a_step_resumes_to_the_same_end(tmp_path, tiny_hp, tiny_run,
                                                          without_times, method):
    """--stop-at: a run left partial at an evaluation step, skipped there when asked again
    (nothing rewritten), then finished as if it had never stopped."""
    hp = tiny_hp[method]
    whole = train_run(method, 0, tiny_run, tmp_path / "whole", hp, progress=quiet)
    out = tmp_path / "cut"
    paths = RunPaths.of(out, method, 0)
    stopped = train_run(method, 0, tiny_run, out, hp, progress=quiet, stop_at=40)
    assert stopped == {"method": method, "seed": 0, "stopped_at": 40}
    assert check_runs(method, [0], tiny_run, out, hp) == {0: "partial"}
    assert [r["step"] for r in read_jsonl(paths.records)] == [0, 20, 40]
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and "lock" not in p.name}
    again = train_run(method, 0, tiny_run, out, hp, progress=quiet, stop_at=20)
    assert again["stopped_at"] == 40
    assert {p: p.read_bytes() for p in before} == before
    with pytest.raises(ValueError, match="not an evaluation step"):
        train_run(method, 0, tiny_run, out, hp, progress=quiet, stop_at=30)
    finished = train_run(method, 0, tiny_run, out, hp, progress=quiet)
    assert without_times(read_jsonl(paths.records)) == without_times(
        read_jsonl(RunPaths.of(tmp_path / "whole", method, 0).records))
    assert finished["final_normalized_mean"] == whole["final_normalized_mean"]


@pytest.mark.parametrize("method", ["sac", "ddpg"])
def test_normalised_observations_and_final_evaluation_resume_exactly(
        tmp_path, tiny_hp, tiny_run, without_times, method):
    """A run that standardises its observations (VecNormalize, statistics kept as plain
    numbers beside the model) and evaluates its finished policy once more resumes as if never
    cut, and keeps what the finished model needs to act."""
    hp = dataclasses.replace(tiny_hp[method], normalize_observations=True,
                             observation_epsilon=1e-4)
    run = dataclasses.replace(tiny_run, final_episodes=3)
    whole = train_run(method, 0, run, tmp_path / "whole", hp, progress=quiet)
    out = tmp_path / "cut"
    with pytest.raises(Interrupted):
        train_run(method, 0, run, out, hp, progress=quiet, on_checkpoint=interrupt_at(40))
    resumed = train_run(method, 0, run, out, hp, progress=quiet)
    cut, full = RunPaths.of(out, method, 0), RunPaths.of(tmp_path / "whole", method, 0)
    assert without_times(read_jsonl(cut.records)) == without_times(read_jsonl(full.records))
    final = read_jsonl(cut.final)
    assert len(final) == 1 and len(final[0]["lengths"]) == 3
    assert final[0]["step"] == run.steps
    assert without_times(final) == without_times(read_jsonl(full.final))
    assert resumed["final_sha256"] and whole["final_sha256"]
    kept = sorted(p.name.split(".", 1)[1] for p in cut.checkpoints.glob("step*"))
    assert kept == ["model.zip", "normalizer.json"]  # the replay buffer and env are dropped
    # settings name the normalisation; a run without it keeps its settings as they were
    settings = json.loads(cut.settings.read_text())
    assert settings["hyperparameters"]["normalize_observations"] is True
    assert settings["run"]["final_episodes"] == 3


def test_settings_leave_out_late_fields_at_their_defaults(tiny_hp, tiny_run):
    from baselines.run_state import run_settings

    settings = run_settings("sac", 0, tiny_hp["sac"], tiny_run)
    assert "normalize_observations" not in settings["hyperparameters"]
    assert "final_episodes" not in settings["run"]


def test_provenance_records_when_each_session_started(tmp_path, tiny_hp, tiny_run):
    """Each session's start time (UTC) is carried into the run's provenance, so that a
    stage's start after the commit of its rules is read from its records."""
    import datetime as dt

    out = tmp_path / "run"
    with pytest.raises(Interrupted):
        train_run("sac", 0, tiny_run, out, tiny_hp["sac"], progress=quiet,
                  on_checkpoint=interrupt_at(20))
    train_run("sac", 0, tiny_run, out, tiny_hp["sac"], progress=quiet)
    started = json.loads(RunPaths.of(out, "sac", 0).provenance.read_text())["time"][
        "started_utc"]
    assert len(started) == 2
    times = [dt.datetime.fromisoformat(t) for t in started]
    assert times[0] <= times[1] and all(t.tzinfo is not None for t in times)
