"""Command-line argument handling and one end-to-end run on the real evaluation."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from iql import cli
from tests.iql.helpers import synthetic_arrays, write_npz

ROOT = Path(__file__).resolve().parents[2]


def _run(capsys, *argv):
    code = cli.main(list(argv))
    err = capsys.readouterr().err.strip()
    return code, err


def _base(dataset, out, **over):
    args = {"--dataset": str(dataset), "--seeds": "0-1", "--steps": "20", "--eval-every": "10",
            "--out": str(out)}
    args.update(over)
    flat = ["train"]
    for k, v in args.items():
        if v is not None:
            flat += [k, v]
    return flat


@pytest.mark.parametrize("over, message", [
    ({"--dataset": "/nonexistent/x.npz"}, "not found"),
    ({"--seeds": "5-2"}, "end before start"),
    ({"--seeds": "a-b"}, "bad seed range"),
    ({"--seeds": "0-1,1"}, "repeats"),
    ({"--seeds": "0-5000"}, "seeds must be in"),
    ({"--steps": "0"}, "--steps must be in [1,"),
    ({"--steps": "-5"}, "--steps must be in [1,"),
    ({"--steps": str(10**30)}, "--steps must be in [1,"),
    ({"--steps": "ten"}, "not an integer"),
    ({"--eval-every": "0"}, "--eval-every must be in [1,"),
    ({"--learner": "sac"}, "invalid choice"),
    ({"--rewards": "otr"}, "invalid choice"),
    ({"--learner": "bc", "--rewards": "labels"}, "--rewards: learner bc trains on none rewards"),
    ({"--keep-paths-at": "15"}, "not evaluation steps"),
    ({"--stop-at": "15"}, "--stop-at 15 is not an evaluation step"),
    ({"--stop-at": "0"}, "--stop-at must be in [1,"),
    ({"--eval-episodes": "0"}, "--eval-episodes must be in [1, 1000]"),
    ({"--expectile": "1.5"}, "expectile"),
    ({"--expectile": "1"}, "expectile must be in (0, 1)"),
    ({"--temperature": "nan"}, "--temperature must be finite"),
    ({"--actor-lr": "inf"}, "--actor-lr must be finite"),
    ({"--hidden": "0,4"}, "entries must be >= 1"),
    ({"--seeds": None}, "required"),
    ({"--learner": "bc", "--expectile": "0.9"}, "--expectile does not apply to --learner bc"),
])
def test_bad_arguments_fail_on_one_line_without_output(tmp_path, capsys, over, message):
    dataset = write_npz(tmp_path / "d.npz", synthetic_arrays(n_episodes=2, length=3))
    out = tmp_path / "out"
    code, err = _run(capsys, *_base(dataset, out, **over))
    assert code != 0
    assert message in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_a_reward_source_the_dataset_lacks(tmp_path, capsys):
    dataset = write_npz(tmp_path / "unlabelled.npz", synthetic_arrays(n_episodes=2, length=3),
                        drop=("rewards",))
    code, err = _run(capsys, *_base(dataset, tmp_path / "out"))
    assert code == 1 and "lacks field(s) ['rewards']" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_non_empty_foreign_out_folder(tmp_path, capsys):
    dataset = write_npz(tmp_path / "d.npz", synthetic_arrays(n_episodes=2, length=3))
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("mine")
    code, err = _run(capsys, *_base(dataset, tmp_path / "out"))
    assert code == 1 and "not empty" in err
    assert os.listdir(tmp_path / "out") == ["keep.txt"]


def test_parse_seeds():
    assert cli.parse_seeds("0-9") == list(range(10))
    assert cli.parse_seeds("3") == [3]
    assert cli.parse_seeds("0-2,7") == [0, 1, 2, 7]


@pytest.mark.slow
def test_end_to_end_on_the_real_evaluation(tmp_path):
    dataset = write_npz(tmp_path / "d.npz", synthetic_arrays(n_episodes=4, length=10))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "iql", *_base(dataset, out), "--hidden", "16,16",
           "--batch-size", "32", "--eval-episodes", "2", "--keep-paths", "1",
           "--updates-per-call", "10", "--fast-compile", "--rewards", "true"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "final mean normalised return" in proc.stdout
    from iql.train import read_records

    records = read_records(out)
    assert [(r["step"], r["seed"]) for r in records] == [(s, k) for s in (0, 10, 20)
                                                         for k in (0, 1)]
    assert all(r["method"] == "iql" and len(r["returns"]) == 2 for r in records)
    settings = json.loads((out / "settings.json").read_text())
    assert (settings["learner"], settings["rewards"]) == ("iql", "true")
    assert all(0 < n <= 500 for r in records for n in r["lengths"])
    assert sorted(p.name for p in (out / "paths").iterdir()) == ["step_00000010.npz",
                                                                 "step_00000020.npz"]
    # the same command again finds the run complete and leaves it as it is
    before = (out / "results.jsonl").read_bytes()
    again = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and "already complete" in again.stderr
    assert (out / "results.jsonl").read_bytes() == before
