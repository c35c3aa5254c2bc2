"""Committed runs that cannot be lost silently, names that stay inside the checkout, and
sittings that stop cleanly (issue: nothing silently wrong, round four)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from iql import cli as iql_cli
from iql import train as iql_train
from tests.reliability.test_runs import _one_line, _partial_iql_run, dataset, fake_env, iql_argv

__all__ = ["dataset", "fake_env"]  # fixtures shared with test_runs
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("finished", [False, True])
def test_a_deleted_iql_checkpoint_is_refused_not_retrained(tmp_path, dataset, fake_env, capfd,
                                                           finished):
    out = tmp_path / "run"
    if finished:
        assert iql_cli.main(iql_argv(dataset, out)) == 0
    else:
        _partial_iql_run(dataset, out, fake_env, capfd)
    records = (out / iql_train.RECORDS_FILE).read_bytes()
    (out / iql_train.CHECKPOINT_FILE).unlink()
    capfd.readouterr()
    assert iql_cli.main(iql_argv(dataset, out)) == 1
    err = _one_line(capfd)
    assert "checkpoint.npz is missing" in err and "restore" in err, err
    assert (out / iql_train.RECORDS_FILE).read_bytes() == records  # nothing emptied
    assert iql_cli.main([*iql_argv(dataset, out), "--check"]) == 1


@pytest.mark.parametrize("name", ["../../..", "a/b", "", ".hidden", "x y", "..", "ok;rm"])
def test_profile_names_must_be_safe_path_components(tmp_path, name):
    from pipeline.grid.profiles import ConfigError, load_profile

    path = tmp_path / "profiles.toml"
    path.write_text(f'["{name}"]\ndescription = "x"\n')
    with pytest.raises(ConfigError, match="not a safe name"):
        load_profile(name, path)


def test_a_profile_name_from_the_command_line_never_reaches_a_path():
    done = subprocess.run(["make", "--no-print-directory", "-n", "status",
                           "PROFILE=../../../tmp/x"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode != 0 and "not a safe name" in done.stdout + done.stderr


def test_until_is_never_pasted_into_a_shell(tmp_path):
    marker = tmp_path / "ran"
    done = subprocess.run(["make", "--no-print-directory", "sitting", "PROFILE=table2",
                           f"UNTIL=12:00; touch {marker}"], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, "PY": sys.executable})
    assert not marker.exists()
    assert done.returncode != 0


def test_a_terminated_sitting_stops_its_stages(tmp_path):
    """SIGTERM to a sitting ends the stages it started (each in its own process group) before
    it exits, instead of leaving them to train unsupervised."""
    from pipeline.run import sitting

    child = tmp_path / "child.pid"
    code = ("import os, sys, time\n"
            f"open({str(child)!r}, 'w').write(str(os.getpid()))\n"
            "time.sleep(120)\n")
    process = sitting.start_stage([sys.executable, "-c", code], tmp_path / "log")
    for _ in range(100):
        if child.exists() and child.read_text():
            break
        time.sleep(0.05)
    pid = int(child.read_text())
    sitting.stop_stages({"x": (process, None)})
    assert process.poll() is not None
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert signal.SIGTERM  # the signal the sitting forwards


def test_a_group_without_records_fails_the_summary_unless_partial(tmp_path, capsys,
                                                                   monkeypatch):
    """A deleted group folder (say the headline's) is named, not summarised as absent into
    claims that then read "inconclusive"; --partial, between sittings, still writes."""
    import json

    import numpy as np

    from env.evaluation import eval_record
    from infra.jsonl import append_jsonl
    from pipeline.analysis import summary

    results = tmp_path / "results"
    for seed in (0, 1):  # the tiny profile's headline budget: seeds 0-1, 200 steps, 4 episodes
        append_jsonl(results / "runs" / "otr10" / f"seed{seed}.jsonl",
                     [eval_record("iql", seed, s, np.full(4, 400.0), [500] * 4)
                      for s in (0, 100, 200)])
    monkeypatch.setattr(summary, "results_dir", lambda profile: results)
    out = tmp_path / "summary.json"
    assert summary.main(["--profile", "tiny", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "has no records" in err and "--partial" in err and not out.exists()
    assert summary.main(["--profile", "tiny", "--out", str(out), "--partial"]) == 0
    written = json.loads(out.read_text())
    assert list(written["groups"]) == ["otr10"] and "otr1" in written["missing"]


@pytest.mark.parametrize("field, value", [("seed", 1.7), ("seed", True), ("step", "100"),
                                          ("step", -5)])
def test_a_seed_or_step_of_the_wrong_type_is_named(tmp_path, field, value):
    import json

    from infra.cli import InputError
    from pipeline.analysis.aggregate import load_group
    from pipeline.run.status import reached_steps

    record = {"seed": 1, "step": 0, "normalized_returns": [0.5], "lengths": [500],
              field: value}
    (tmp_path / "seed1.jsonl").write_text(json.dumps(record) + "\n")
    with pytest.raises(ValueError, match=rf"seed1\.jsonl:1: {field} must be"):
        load_group("g", tmp_path)
    if not (isinstance(value, int) and not isinstance(value, bool)):
        with pytest.raises(InputError, match=r"seed1\.jsonl:1: seed and step must be"):
            reached_steps(tmp_path, [1])


def test_partial_summary_between_sittings_lists_a_group_as_incomplete(tmp_path, monkeypatch):
    """Seeds at different steps (one stage of a sitting done, the next not) are the normal
    state between sittings: --partial lists the group under incomplete."""
    import numpy as np

    from env.evaluation import eval_record
    from infra.jsonl import append_jsonl
    from pipeline.analysis import summary

    results = tmp_path / "results"
    for seed, steps in ((0, (0, 100, 200)), (1, (0, 100))):
        append_jsonl(results / "runs" / "otr10" / f"seed{seed}.jsonl",
                     [eval_record("iql", seed, s, np.full(4, 400.0), [500] * 4)
                      for s in steps])
    monkeypatch.setattr(summary, "results_dir", lambda profile: results)
    built, _ = summary.build_summary("tiny", results=results)
    assert "missing evaluations" in built["incomplete"]["otr10"]


def test_a_curve_shorter_than_its_steps_is_named(tmp_path):
    import json

    from infra.cli import InputError
    from pipeline.analysis.summary_schema import read_summary

    stored = json.loads((ROOT / "results/stored/tiny/summary.json").read_text())
    name = next(iter(stored["groups"]))
    stored["groups"][name]["curve"]["mean"] = stored["groups"][name]["curve"]["mean"][:-1]
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(stored))
    with pytest.raises(InputError, match=rf"groups\.{name}\.curve\.mean must hold one value"):
        read_summary(path)


def _edit_first_record(path: Path) -> None:
    """A same-length edit of the first record (a digit of a return changed)."""
    data = bytearray(path.read_bytes())
    i = data.index(b'"returns": [') + len(b'"returns": [')
    data[i] = ord("9") if data[i] != ord("9") else ord("8")
    path.write_bytes(bytes(data))


def test_an_edited_record_of_a_partial_iql_run_is_refused_on_resume(tmp_path, dataset,
                                                                     fake_env, capfd):
    out = tmp_path / "run"
    _partial_iql_run(dataset, out, fake_env, capfd)
    _edit_first_record(out / iql_train.RECORDS_FILE)
    edited = (out / iql_train.RECORDS_FILE).read_bytes()
    assert iql_cli.main(iql_argv(dataset, out)) == 1
    assert "does not begin with the records its checkpoint committed" in _one_line(capfd)
    assert (out / iql_train.RECORDS_FILE).read_bytes() == edited  # nothing cut or appended


def test_a_checkpoint_of_another_run_is_refused_not_spliced(tmp_path, dataset, fake_env, capfd):
    from tests.iql.helpers import synthetic_arrays, write_npz

    other_data = write_npz(tmp_path / "other.npz", synthetic_arrays(n_episodes=4, length=10,
                                                                    seed=7))
    mine, other = tmp_path / "mine", tmp_path / "other"
    _partial_iql_run(dataset, mine, fake_env, capfd)
    _partial_iql_run(other_data, other, fake_env, capfd)
    records = (mine / iql_train.RECORDS_FILE).read_bytes()
    (mine / iql_train.CHECKPOINT_FILE).write_bytes(
        (other / iql_train.CHECKPOINT_FILE).read_bytes())
    assert iql_cli.main(iql_argv(dataset, mine)) == 1
    assert "checkpoint" in _one_line(capfd)
    assert (mine / iql_train.RECORDS_FILE).read_bytes() == records


@pytest.mark.parametrize("tamper", ["last record again", "a record inserted"])
def test_a_finished_iql_run_with_records_added_is_refused(tmp_path, dataset, fake_env, capfd,
                                                          tamper):
    out = tmp_path / "run"
    assert iql_cli.main(iql_argv(dataset, out)) == 0
    path = out / iql_train.RECORDS_FILE
    lines = path.read_text().splitlines(keepends=True)
    if tamper == "last record again":
        lines.append(lines[-1])
    else:
        lines.insert(-2, lines[2])
    path.write_text("".join(lines))
    capfd.readouterr()
    assert iql_cli.main([*iql_argv(dataset, out), "--check"]) == 1
    assert "not what the finished run wrote" in _one_line(capfd)


def test_an_edited_record_of_a_partial_sb3_run_is_refused_on_resume(tmp_path):
    from baselines.run_state import RunError, RunPaths
    from baselines.sb3_runs import train_run
    from tests.baselines.conftest import TINY_HP, TINY_RUN

    class Stop(Exception):
        pass

    def stop_at(step: int) -> None:
        if step == 40:
            raise Stop

    out = tmp_path / "sb3"
    with pytest.raises(Stop):
        train_run("sac", 0, TINY_RUN, out, TINY_HP["sac"], progress=lambda line: None,
                  on_checkpoint=stop_at)
    paths = RunPaths.of(out, "sac", 0)
    _edit_first_record(paths.records)
    with pytest.raises(RunError, match="does not begin with the records"):
        train_run("sac", 0, TINY_RUN, out, TINY_HP["sac"], progress=lambda line: None)


@pytest.mark.parametrize("options, message", [
    (["--epsilon", "-5"], "--epsilon"),
    (["--epsilon"], "expected one argument"),
    (["--iterations", "many"], "--iterations"),
])
def test_labeller_option_values_are_checked_with_the_grid(options, message):
    import dataclasses

    from pipeline.grid.experiments import GridError, load_grid
    from pipeline.grid.hyperparameters import check_grid

    grid = load_grid()
    assert check_grid(grid) >= 0  # the repository's own options pass
    labellers = dict(grid.labellers)
    labellers["otr10-std"] = dataclasses.replace(labellers["otr10-std"], options=tuple(options))
    with pytest.raises(GridError, match=rf"labellers\.otr10-std: .*{message}"):
        check_grid(dataclasses.replace(grid, labellers=labellers))


def test_a_trajectory_beside_a_task_that_has_another_is_refused():
    import gymnasium as gym

    import env  # noqa: F401  (registers ActiveTrack-v0)

    with pytest.raises(ValueError, match="conflicts with the task's trajectory"):
        gym.make("ActiveTrack-v0", trajectory="square", task="authors")
    assert gym.make("ActiveTrack-v0", task="authors").unwrapped.task.trajectory == \
        "authors_square"
    assert gym.make("ActiveTrack-v0").unwrapped.task.trajectory == "square"


def _resume_profile(tmp_path: Path) -> dict:
    from pipeline.grid.profiles import load_profile
    from tests.pipeline.test_resume_profile import PROFILE

    (tmp_path / "profiles.toml").write_text(PROFILE)
    return load_profile("resume", tmp_path / "profiles.toml")


def _iql_run_folder(folder: Path, steps: int, records: list[int]) -> None:
    import json

    from tests.pipeline.test_resume_profile import checkpoint_at

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "results.jsonl").write_text("".join(
        json.dumps({"seed": 0, "step": k, "wall_s": 1.0 + k}) + "\n" for k in records))
    (folder / "settings.json").write_text(json.dumps(
        {"run": {"steps": steps, "eval_every": 100, "eval_episodes": 2}}))
    checkpoint_at(folder, records[-1])


def test_a_run_of_another_budget_is_refused_in_status_not_estimated(tmp_path):
    """After a budget change every start of a committed run refuses it: status says so (no
    time left, not ready to start) instead of reporting it partial."""
    from pipeline.grid.experiments import load_grid
    from pipeline.run.status import REFUSED, TO_RUN, ready, report, stage_states

    profile = _resume_profile(tmp_path)
    folder = tmp_path / "results/resume/runs/otr10/seeds-0"
    _iql_run_folder(folder, 200, [0, 100])  # the profile's own budget: fine
    states = {s.stage.key: s for s in stage_states(load_grid(), profile, tmp_path)}
    assert states["run-otr10-seeds-0"].state == TO_RUN
    _iql_run_folder(folder, 400, [0, 100])  # made when the budget was 400 steps
    states = {s.stage.key: s for s in stage_states(load_grid(), profile, tmp_path)}
    refused = states["run-otr10-seeds-0"]
    assert refused.state == REFUSED and "steps 400 (now 200)" in refused.why
    assert states["run-otr10-seeds-0-to100"].state == REFUSED
    assert refused.stage.key not in {s.stage.key for s in ready(list(states.values()))}
    text = report(list(states.values()), "resume", 45, 2)
    assert "2 refused" in text and "steps 400 (now 200)" in text


def test_chunk_folders_of_another_chunking_are_listed(tmp_path):
    from pipeline.grid.experiments import load_grid
    from pipeline.grid.stages import stages
    from pipeline.run.status import left_over_chunks

    profile = _resume_profile(tmp_path)  # one seed per stage: seeds-0, seeds-1
    stray = tmp_path / "results/resume/runs/otr10/seeds-0-1"  # two seeds per stage
    _iql_run_folder(stray, 200, [0, 100])
    run_stages = [s for s in stages(load_grid(), profile) if s.group is not None]
    assert left_over_chunks(run_stages, tmp_path) == [stray]
    (tmp_path / "results/resume/runs/otr10/seeds-0").mkdir()
    assert left_over_chunks(run_stages, tmp_path) == [stray]
