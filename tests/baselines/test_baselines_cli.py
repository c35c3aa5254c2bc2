"""`python -m baselines`: one-line errors without output, and small end-to-end runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.cli import main, parse_seeds
from baselines.speed import measure_speed
from infra.jsonl import read_jsonl

ROOT = Path(__file__).resolve().parents[2]


def test_parse_seeds():
    assert parse_seeds("0-9") == tuple(range(10))
    assert parse_seeds("7") == (7,)
    assert parse_seeds("5-6,0,2") == (0, 2, 5, 6)


TRAIN = ["train", "sac", "--seeds", "0-1", "--steps", "100", "--eval-every", "50"]


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "td3", "--out", "OUT"],
        [*TRAIN, "--out", "OUT", "--seeds", "5-2"],
        [*TRAIN, "--out", "OUT", "--seeds", "x"],
        [*TRAIN, "--out", "OUT", "--seeds", "0-1000"],
        [*TRAIN, "--out", "OUT", "--seeds", "1,1"],
        [*TRAIN, "--out", "OUT", "--seeds", ""],
        [*TRAIN, "--out", "OUT", "--steps", "0"],
        [*TRAIN, "--out", "OUT", "--steps", "1e5"],
        [*TRAIN, "--out", "OUT", "--eval-every", "0"],
        [*TRAIN, "--out", "OUT", "--eval-every", "-5"],
        [*TRAIN, "--out", "OUT", "--eval-episodes", "0"],
        [*TRAIN, "--out", "OUT", "--eval-episodes", "2000"],
        [*TRAIN, "--out", "OUT", "--workers", "0"],
        [*TRAIN, "--out", "OUT", "--stop-at", "60"],
        [*TRAIN, "--out", "OUT", "--stop-at", "0"],
        [*TRAIN, "--out", "OUT", "--max-episode-steps", "0"],
        [*TRAIN, "--out", "FILE"],
        TRAIN,
        ["reference", "oracle", "--out", "OUT"],
        ["reference", "zero", "--out", "OUT", "--seeds", "3-1"],
        ["reference", "zero", "--out", "FILE"],
        ["speed", "sac", "--steps", "0"],
        ["speed", "sac", "--steps", "1" + "0" * 30],
        ["speed", "ppo"],
        [],
    ],
)
def test_bad_arguments_fail_in_one_line_and_write_nothing(tmp_path, capsys, argv):
    (tmp_path / "FILE").write_text("not a directory\n")
    argv = [str(tmp_path / a) if a in ("OUT", "FILE") else a for a in argv]
    assert main(argv) != 0
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["FILE"]


@pytest.mark.slow
def test_cli_trains_two_seeds_in_two_processes_then_skips_them(tmp_path, capfd):
    argv = [*TRAIN, "--eval-episodes", "2", "--max-episode-steps", "20", "--out", str(tmp_path)]
    assert main([*argv, "--workers", "2"]) == 0
    for seed in (0, 1):
        records = read_jsonl(tmp_path / "sac" / f"seed{seed}.jsonl")
        assert [r["step"] for r in records] == [0, 50, 100]
        assert json.loads((tmp_path / "sac" / f"seed{seed}.summary.json").read_text())["finished"]
    out = capfd.readouterr().out
    assert out.count(" step ") == 6 and "final normalised return" in out
    # The same command again: both runs are finished and skipped.
    assert main(argv) == 0
    assert capfd.readouterr().out.count("skipped") == 2
    # Other settings on the same output: refused in one line.
    code = main([*argv, "--eval-every", "25"])
    err = capfd.readouterr().err.strip()
    assert code == 1 and "\n" not in err and "other settings" in err


def test_module_entry_point_reports_bad_arguments():
    run = subprocess.run(
        [sys.executable, "-m", "baselines", "train", "sac", "--seeds", "5-2", "--out", "x"],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.startswith("error: ") and run.stderr.count("\n") == 1
    assert not (ROOT / "x").exists()


def test_cli_reference_writes_one_record_per_seed(tmp_path, capsys):
    argv = ["reference", "zero", "expert", "--seeds", "0-2", "--eval-episodes", "2"]
    assert main([*argv, "--max-episode-steps", "30", "--out", str(tmp_path)]) == 0
    for name in ("zero", "expert"):
        for seed in range(3):
            (record,) = read_jsonl(tmp_path / name / f"seed{seed}.jsonl")
            assert record["method"] == name and record["seed"] == seed
    assert "expert: normalised return" in capsys.readouterr().out


def test_speed_measurement_runs_after_warm_up():
    result = measure_speed("ddpg", steps=20)
    assert result["steps"] == 20 and result["updates"] == 20
    assert result["env_steps_per_s"] > 0 and result["machine"]["torch_threads"] == 1


def test_verify_runs_confirms_committed_sb3_runs_and_refuses_changed_ones(tmp_path):
    from baselines.run_state import verify_runs
    from baselines.sb3_runs import train_run
    from infra.run import RunError
    from tests.baselines.conftest import TINY_HP, TINY_RUN

    assert verify_runs("sac", [0], TINY_RUN, tmp_path, TINY_HP["sac"]) == {0: ("new", 0)}
    train_run("sac", 0, TINY_RUN, tmp_path, TINY_HP["sac"], progress=lambda line: None,
              stop_at=40)
    assert verify_runs("sac", [0], TINY_RUN, tmp_path, TINY_HP["sac"]) == {0: ("partial", 40)}
    train_run("sac", 0, TINY_RUN, tmp_path, TINY_HP["sac"], progress=lambda line: None)
    assert verify_runs("sac", [0], TINY_RUN, tmp_path, TINY_HP["sac"]) == {0: ("done", 80)}
    records = tmp_path / "sac" / "seed0.jsonl"
    records.write_text(records.read_text()[:-40])
    with pytest.raises(RunError, match="not what the finished run wrote"):
        verify_runs("sac", [0], TINY_RUN, tmp_path, TINY_HP["sac"])


@pytest.mark.slow  # sbx compiles its updates first: most of a minute on a busy 2-core machine
def test_speed_measures_the_library_it_is_asked_for(tmp_path):
    out = tmp_path / "speed.json"
    assert main(["speed", "sac", "--steps", "5", "--library", "sbx", "--out", str(out)]) == 0
    (result,) = json.loads(out.read_text())
    assert result["library"] == "sbx" and result["machine"]["sbx-rl"] != "absent"
    assert "intra_op_parallelism_threads=1" in result["machine"]["xla_flags"]
