"""A resumable profile run in two sittings: half its stages made and committed in one
checkout, the rest made in a fresh clone of that commit, without retraining what was
committed (profiles.toml `resumable`, budgets' `seeds_per_stage` and `steps_per_stage`)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

from infra.paths import ROOT
from pipeline.grid.experiments import GridError, budget, load_grid
from pipeline.grid.profiles import load_profile
from pipeline.grid.stages import stages
from pipeline.run.status import DONE, PARTIAL, TO_RUN, stage_states

SIZES = """expected_minutes = 1
data_seed = 0
experts = 10
unlabeled = 4
eval_episodes = 2
resumable = true
"""
PROFILE = f"""
[resume]
description = "two sittings (test)"
{SIZES}groups = ["otr10", "sac", "zero"]
budgets.reference = {{ seeds = "0" }}
[resume.budgets.headline]
seeds = "0-1"
steps = 200
eval_every = 100
seeds_per_stage = 1
steps_per_stage = 100
[resume.budgets.online]
seeds = "0"
steps = 300
eval_every = 150
seeds_per_stage = 1
steps_per_stage = 150
"""
IGNORE = "!/results/resume/**/checkpoint.npz\n!/results/resume/**/checkpoints/\n"


def _git(repo: Path, *args: str) -> str:
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}
    return subprocess.run(["git", *args], cwd=repo, env=env, check=True, capture_output=True,
                          text=True).stdout


def _make(repo: Path, *targets: str) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    run = subprocess.run(["make", "--no-print-directory", "-o", "setup", "PROFILE=resume",
                          *targets], cwd=repo, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return run.stdout


def _checkout(tmp: Path) -> Path:
    """A git repository holding this working tree's files and the test profile."""
    repo = tmp / "first"
    files = subprocess.run(["git", "ls-files", "-z", "-co", "--exclude-standard"], cwd=ROOT,
                           check=True, capture_output=True).stdout.split(b"\0")
    for name in (f.decode() for f in files if f):
        if name == ".venv" or name.startswith(("results/", "data/", "build/")):
            continue
        if (ROOT / name).is_file():
            (repo / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, repo / name)
    (repo / "profiles.toml").write_text((ROOT / "profiles.toml").read_text() + PROFILE)
    (repo / ".gitignore").write_text((ROOT / ".gitignore").read_text() + IGNORE)
    _git(repo, "init", "-q")
    _git(repo, "add", "-A")
    _git(repo, "commit", "-q", "-m", "code")
    return repo


def _files(repo: Path, folder: str) -> dict[str, bytes]:
    """The bytes of every committed file below `folder` of `repo`."""
    names = _git(repo, "ls-files", folder).split()
    assert names, folder
    return {name: (repo / name).read_bytes() for name in names}


def _venv(repo: Path) -> None:
    (repo / ".venv").symlink_to(ROOT / ".venv")


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".venv/bin/python").exists(),
                    reason="needs git and the project's .venv")
def test_half_a_profile_committed_then_finished_in_a_fresh_clone(tmp_path):
    repo = _checkout(tmp_path)
    _venv(repo)
    stamps = "build/stamps/resume"
    # First sitting: seed 0 of otr10 to the end, seed 1 halfway, SAC halfway, the reference.
    _make(repo, f"{stamps}/otr10/seeds-0.done", f"{stamps}/otr10/seeds-1-to100.done",
          f"{stamps}/sac/seeds-0-to150.done", "results/resume/runs/zero/seed0.jsonl")
    runs = repo / "results/resume/runs"
    records = (runs / "otr10/seeds-1/results.jsonl").read_text().splitlines()
    assert {json.loads(r)["step"] for r in records} == {0, 100}
    assert (runs / "otr10/seeds-1/checkpoint.npz").is_file()
    _git(repo, "add", "results")
    _git(repo, "commit", "-q", "-m", "first sitting")
    committed = _git(repo, "ls-files", "results")
    assert "results/resume/runs/otr10/seeds-1/checkpoint.npz" in committed  # partial: kept
    assert "results/resume/data/square-mixed-v1/labels-otr10.npz" in committed  # inputs
    assert ".lock" not in committed
    first = {name: _files(repo, f"results/resume/runs/{name}") for name in
             ("otr10/seeds-0", "zero")}
    halfway = {name: (runs / name).read_text() for name in
               ("otr10/seeds-1/results.jsonl", "sac/seeds-0/sac/seed0.jsonl")}

    # Second sitting: a fresh clone (no stamps, no data/) finishes the profile.
    clone = tmp_path / "second"
    subprocess.run(["git", "clone", "-q", str(repo), str(clone)], check=True)
    _venv(clone)
    states = {s.stage.key: s.state for s in stage_states(
        load_grid(clone / "experiments.toml"), load_profile("resume", clone / "profiles.toml"),
        clone)}
    assert states["run-otr10-seeds-0"] == DONE and states["run-zero"] == DONE
    assert states["run-otr10-seeds-1-to100"] == DONE
    assert states["run-otr10-seeds-1"] == TO_RUN and states["run-sac-seeds-0"] == TO_RUN
    out = _make(clone, "results/resume/summary.json")
    assert "env collect" not in out and "otr label" not in out  # committed inputs kept
    runs2 = clone / "results/resume/runs"
    for name, files in first.items():  # finished runs: not retrained, not rewritten
        assert {k: (clone / k).read_bytes() for k in files} == files, name
    for name, text in halfway.items():  # partial runs: resumed, their first half kept
        now = (runs2 / name).read_text()
        assert now.startswith(text) and len(now) > len(text), name
    summary = json.loads((clone / "results/resume/summary.json").read_text())
    assert summary["groups"]["otr10"]["seeds"] == [0, 1]
    assert summary["groups"]["otr10"]["final_step"] == 200
    assert summary["groups"]["sac"]["final_step"] == 300
    kept = runs2 / "sac/seeds-0/sac/checkpoints/seed0"  # finished: its model, no replay buffer
    assert list(kept.glob("*.model.zip")) and not list(kept.glob("*.training.*"))


def test_stage_states_follow_the_records_not_the_stamps(tmp_path):
    """A stage is done only when every seed has its last evaluation; one killed midway is
    partial (or to run, when it has not passed the step it starts from)."""
    root = tmp_path
    (root / "profiles.toml").write_text(PROFILE)
    profile = load_profile("resume", root / "profiles.toml")
    grid = load_grid()
    folder = root / "results/resume/runs/otr10/seeds-0"
    folder.mkdir(parents=True)

    def write(steps: list[int]) -> None:
        (folder / "results.jsonl").write_text("".join(
            json.dumps({"seed": 0, "step": k, "wall_s": 1.0 + k}) + "\n" for k in steps))
        checkpoint_at(folder, steps[-1])

    def state(key: str) -> str:
        return {s.stage.key: s.state for s in stage_states(grid, profile, root)}[key]

    assert state("run-otr10-seeds-0-to100") == TO_RUN
    write([0])
    assert state("run-otr10-seeds-0-to100") == TO_RUN
    write([0, 100])
    assert state("run-otr10-seeds-0-to100") == DONE
    assert state("run-otr10-seeds-0") == TO_RUN  # starts at 100: nothing past it yet
    write([0, 100, 150])  # a record past the start (a stage's run killed before its end)
    assert state("run-otr10-seeds-0") == PARTIAL
    write([0, 100, 200])
    assert state("run-otr10-seeds-0") == DONE
    # a record past the run's checkpoint (a stray or faked final record) does not finish it
    checkpoint_at(folder, 100)
    assert state("run-otr10-seeds-0") == TO_RUN
    (folder / "checkpoint.npz").unlink()
    assert state("run-otr10-seeds-0-to100") == TO_RUN


def checkpoint_at(folder, step: int) -> None:
    """An IQL checkpoint whose metadata says it is at `step` (no parameters needed here)."""
    import numpy as np

    meta = np.frombuffer(json.dumps({"step": step}).encode(), dtype=np.uint8)
    np.savez(folder / "checkpoint.npz", __meta__=meta)


def test_stage_splitting_is_checked(tmp_path):
    base = tomllib.loads(PROFILE)["resume"]
    for table, message in (
        ({"seeds": "0-1", "steps": 200, "eval_every": 100, "steps_per_stage": 150},
         "multiple of eval_every"),
        ({"seeds": "0-1", "steps": 200, "eval_every": 100, "seeds_per_stage": 0}, ">= 1"),
    ):
        profile = {**base, "name": "resume", "budgets": {**base["budgets"], "headline": table}}
        with pytest.raises(GridError, match=message):
            budget(profile, "headline")
    plain = {**base, "name": "plain", "resumable": False}
    with pytest.raises(GridError, match="resumable profile"):
        budget(plain, "headline")


def test_split_stages_chain_and_never_clear(tmp_path):
    base = tomllib.loads(PROFILE)["resume"]
    profile = {**base, "name": "resume"}
    run = {s.key: s for s in stages(load_grid(), profile) if s.group is not None}
    assert sorted(run) == ["run-otr10-seeds-0", "run-otr10-seeds-0-to100", "run-otr10-seeds-1",
                           "run-otr10-seeds-1-to100", "run-sac-seeds-0",
                           "run-sac-seeds-0-to150", "run-zero"]
    last, first = run["run-otr10-seeds-1"], run["run-otr10-seeds-1-to100"]
    assert first.targets[0] in last.inputs
    assert "--stop-at 100" in first.command and "--stop-at" not in last.command
    assert "--seeds 1 " in last.command and last.run_dir.endswith("otr10/seeds-1")
    assert not any(s.clear or s.strays or s.marker for s in run.values())


def test_every_resumable_profile_commits_its_checkpoints():
    """.gitignore keeps checkpoints out, except those of the resumable profiles."""
    profiles = tomllib.loads((ROOT / "profiles.toml").read_text())
    resumable = [name for name, p in profiles.items() if p.get("resumable")]
    assert resumable
    for name in resumable:
        for path in (f"results/{name}/runs/g/checkpoint.npz",
                     f"results/{name}/runs/g/sac/checkpoints/seed0/state.json"):
            ignored = subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT)
            assert ignored.returncode == 1, f"{path} is ignored: add it to .gitignore"
    assert subprocess.run(["git", "check-ignore", "-q", "results/standard/runs/g/checkpoint.npz"],
                          cwd=ROOT).returncode == 0


def test_the_next_stages_are_those_whose_earlier_stages_are_done(tmp_path):
    from pipeline.run.status import ready

    (tmp_path / "profiles.toml").write_text(PROFILE)
    profile = load_profile("resume", tmp_path / "profiles.toml")
    folder = tmp_path / "results/resume/runs/otr10/seeds-0"
    folder.mkdir(parents=True)
    (folder / "results.jsonl").write_text("".join(
        json.dumps({"seed": 0, "step": k, "wall_s": 1.0 + k}) + "\n" for k in (0, 100)))
    checkpoint_at(folder, 100)
    keys = {s.stage.key for s in ready(stage_states(load_grid(), profile, tmp_path))}
    assert keys == {"run-otr10-seeds-0", "run-otr10-seeds-1-to100", "run-sac-seeds-0-to150",
                    "run-zero"}


def test_verify_runs_checks_each_committed_run_once_with_its_full_budget_command():
    from pipeline.run.verify_runs import runs_to_verify

    todo = runs_to_verify("table2")
    assert todo, "table2 has committed runs"
    assert all(s.stop_at is None and not s.once and (ROOT / s.run_dir).is_dir() for s in todo)
    assert len({s.run_dir for s in todo}) == len(todo)
    assert all("--stop-at" not in s.argv for s in todo)


ALIKE = f"""
[alike]
description = "two IQL groups (test)"
{SIZES}groups = ["otr10", "constant"]
budgets.headline = {{ seeds = "0-1", steps = 200, eval_every = 100 }}
budgets.control = {{ seeds = "0-3", steps = 200, eval_every = 100, seeds_per_stage = 4 }}
"""


def test_a_group_not_yet_run_is_timed_at_its_learners_measured_rate(tmp_path):
    """IQL on a constant reward, not started, is timed at the rate the profile's OTR + IQL
    runs measured, per vectorised seed, not at the benchmark's."""
    (tmp_path / "profiles.toml").write_text(ALIKE)
    profile = load_profile("alike", tmp_path / "profiles.toml")
    folder = tmp_path / "results/alike/runs/otr10"
    folder.mkdir(parents=True)
    (folder / "results.jsonl").write_text("".join(
        json.dumps({"seed": seed, "step": 100, "wall_s": 50.0}) + "\n" for seed in (0, 1)))
    checkpoint_at(folder, 100)
    left = {s.stage.key: s.seconds_left for s in stage_states(load_grid(), profile, tmp_path)}
    assert left["run-otr10"] == pytest.approx(100 * 0.5)  # its own rate
    assert left["run-constant-seeds-0-3"] == pytest.approx(200 * 0.25 * 4)  # per seed-step
    # groups whose hyper-parameters hold lists (the confirmatory SAC's net_arch) are keyed too
    assert stage_states(load_grid(), load_profile("confirm"), tmp_path)
