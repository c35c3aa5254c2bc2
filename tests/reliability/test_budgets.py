"""The summary holds each group to its budget: a missing or extra seed, a run cut short or
the wrong number of evaluation episodes is refused (one line) or, with --partial, left out
and named; never summarised as if complete."""

from __future__ import annotations

import numpy as np
import pytest

from env.evaluation import eval_record
from infra.jsonl import append_jsonl
from pipeline.analysis import summary as summary_cli
from pipeline.analysis.summary import build_summary

STEPS = (0, 100, 200)  # the tiny profile's headline budget: seeds 0-1, 200 steps, every 100


def _runs(folder, seeds=(0, 1), steps=STEPS, episodes=4):
    for seed in seeds:
        append_jsonl(folder / "results.jsonl", [
            eval_record("iql", seed, step, np.full(episodes, 300.0 + step), [500] * episodes)
            for step in steps])


@pytest.fixture
def results(tmp_path):
    root = tmp_path / "results"
    _runs(root / "runs" / "otr10")
    return root


def test_a_group_that_matches_its_budget_is_summarised(results):
    summary, _ = build_summary("tiny", results=results)
    assert summary["groups"]["otr10"]["seeds"] == [0, 1] and "incomplete" not in summary


@pytest.mark.parametrize("change, reason", [
    (lambda f: _runs(f, seeds=(0,)), "lacks seed 1"),
    (lambda f: _runs(f, seeds=(0, 1, 2)), "holds seed 2, not in budget headline"),
    (lambda f: _runs(f, steps=(0, 100)), "evaluated at steps 0..100 (2), budget headline"),
    (lambda f: _runs(f, episodes=3), "3 episodes per evaluation, the profile 4"),
])
def test_a_group_off_its_budget_is_left_out_and_named(tmp_path, change, reason):
    folder = tmp_path / "results" / "runs" / "otr10"
    change(folder)
    summary, _ = build_summary("tiny", results=tmp_path / "results")
    assert "otr10" not in summary["groups"]
    assert reason in summary["incomplete"]["otr10"]


def test_the_cli_refuses_an_incomplete_group_unless_asked(tmp_path, monkeypatch, capsys):
    root = tmp_path / "results"
    _runs(root / "runs" / "otr10", seeds=(0,))
    for seed in (0, 1):  # a complete reference group beside it
        append_jsonl(root / "runs" / "zero" / f"seed{seed}.jsonl",
                     [eval_record("zero", seed, 0, np.full(4, 200.0), [500] * 4)])
    monkeypatch.setattr(summary_cli, "results_dir", lambda profile: root)
    out = tmp_path / "s.json"
    assert summary_cli.main(["--profile", "tiny", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "lacks seed 1" in err
    assert not out.exists()
    assert summary_cli.main(["--profile", "tiny", "--out", str(out), "--partial"]) == 0
    assert "incomplete, left out: otr10" in capsys.readouterr().out
