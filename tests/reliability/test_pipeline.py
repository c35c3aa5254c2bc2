"""The pipeline tools on bad input: NaN, missing sections, duplicate records, unknown
profiles and corrupt JSON each give one line on stderr, a non-zero exit and no output."""

import copy
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from env.evaluation import eval_record
from infra.jsonl import append_jsonl
from infra.paths import ROOT
from pipeline.analysis import check, claims, summary
from pipeline.analysis.aggregate import group_summary, load_group


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err, err
    return err


def _runs(directory, finals, steps=(0, 100), method="iql"):
    for seed, final in enumerate(finals):
        append_jsonl(directory / f"seed{seed}.jsonl",
                     [eval_record(method, seed, s, np.full(2, final * 500), [500, 500])
                      for s in steps])


@pytest.fixture
def stored(tmp_path):
    groups = {}
    for name, finals, kind in (("otr10", [0.8, 0.82, 0.79], "offline"),
                               ("zero", [0.4, 0.41], "reference")):
        _runs(tmp_path / name, finals)
        groups[name] = {"kind": kind, "label": name, "dir": f"runs/{name}", "learner": name,
                        "dataset": None, "labeller": None, "task": "square",
                        **group_summary(load_group(name, tmp_path / name))}
    return {"profile": "x", "groups": groups, "missing": [],
            "labelling": {"d/otr10": {"rewards": {"mean": 4.8}}},
            "datasets": {"d": {"experts": [0.95, 0.94]}}, "dataset_lengths": {}}


def test_check_fails_on_nan_in_either_summary(stored):
    tol = check.load_tolerances()
    for where in ("ours", "stored"):
        a, b = copy.deepcopy(stored), copy.deepcopy(stored)
        target = a if where == "ours" else b
        target["groups"]["otr10"]["final"]["mean"] = math.nan
        assert any("non-finite" in f for f in check.compare(a, b, tol)), where
        a, b = copy.deepcopy(stored), copy.deepcopy(stored)
        (a if where == "ours" else b)["labelling"]["d/otr10"]["rewards"]["mean"] = math.nan
        assert check.compare(a, b, tol), where


@pytest.mark.parametrize("drop", ["groups", "labelling", "datasets"])
def test_check_fails_on_a_missing_section(stored, drop):
    ours = copy.deepcopy(stored)
    del ours[drop]
    assert any(drop in f for f in check.compare(ours, stored, check.load_tolerances()))


def test_check_fails_on_anything_stored_but_not_regenerated(stored):
    tol = check.load_tolerances()
    for edit, needle in ((lambda s: s["labelling"].pop("d/otr10"), "labelling.d/otr10"),
                         (lambda s: s["datasets"]["d"].pop("experts"), "datasets.d.experts"),
                         (lambda s: s["datasets"]["d"]["experts"].pop(), "stored entries"),
                         (lambda s: s["groups"].pop("zero"), "zero: missing")):
        ours = copy.deepcopy(stored)
        edit(ours)
        assert any(needle in f for f in check.compare(ours, stored, tol)), needle


def test_check_covers_the_curve_not_only_the_final_mean(stored):
    ours = copy.deepcopy(stored)
    ours["groups"]["otr10"]["curve"]["mean"][0] += 0.5
    assert any("mean at step 0" in f for f in check.compare(ours, stored,
                                                            check.load_tolerances()))


def test_check_cli_on_nan_and_corrupt_files(tmp_path, capsys, monkeypatch, stored):
    monkeypatch.setattr(check, "stored_dir", lambda profile: tmp_path / "stored")
    (tmp_path / "stored").mkdir()
    (tmp_path / "stored" / "summary.json").write_text(json.dumps(stored))
    bad = tmp_path / "ours.json"
    bad.write_text(json.dumps(stored).replace("0.8", "NaN", 1))
    assert check.main(["--profile", "x", "--summary", str(bad)]) == 1
    assert "NaN" in one_line_error(capsys)
    bad.write_text("{not json")
    assert check.main(["--profile", "x", "--summary", str(bad)]) == 1
    assert "not valid JSON" in one_line_error(capsys)
    assert check.main(["--profile", "x", "--summary", str(tmp_path / "none.json")]) == 1
    assert "does not exist" in one_line_error(capsys)


def test_summary_refuses_duplicate_records_naming_both_files(tmp_path):
    _runs(tmp_path / "g", [0.5])
    append_jsonl(tmp_path / "g" / "stale.jsonl",
                 [eval_record("m", 0, 100, np.full(2, 1.0), [500, 500])])
    with pytest.raises(ValueError, match=r"seed 0 step 100 recorded twice .*seed0\.jsonl.*"
                                         r"stale\.jsonl"):
        load_group("g", tmp_path / "g")


@pytest.mark.parametrize("record, message", [
    ({"seed": 0, "step": 0, "lengths": [500]}, "lacks"),
    ({"seed": 0, "step": 0, "normalized_returns": [], "lengths": []}, "non-empty"),
    ({"seed": 0, "step": 0, "normalized_returns": [None], "lengths": [500]}, "non-finite"),
    ({"seed": 0, "step": 0, "normalized_returns": [0.5], "lengths": [-1]}, "non-negative"),
])
def test_summary_refuses_malformed_records(tmp_path, record, message):
    (tmp_path / "g").mkdir()
    (tmp_path / "g" / "seed0.jsonl").write_text(json.dumps(record) + "\n")
    with pytest.raises(ValueError, match=message):
        load_group("g", tmp_path / "g")


def test_summary_refuses_nan_tokens_in_records(tmp_path):
    (tmp_path / "g").mkdir()
    (tmp_path / "g" / "seed0.jsonl").write_text(
        '{"seed": 0, "step": 0, "normalized_returns": [NaN], "lengths": [500]}\n')
    with pytest.raises(ValueError, match=r"seed0\.jsonl:1"):
        load_group("g", tmp_path / "g")


def test_summary_of_an_unknown_profile_writes_nothing(tmp_path, capsys):
    out = tmp_path / "summary.json"
    assert summary.main(["--profile", "nope", "--out", str(out)]) == 1
    assert "unknown profile 'nope'" in one_line_error(capsys)
    assert not out.exists()


def test_summary_cli_reports_a_duplicate_in_one_line(tmp_path, capsys, monkeypatch):
    results = tmp_path / "results"
    _runs(results / "runs" / "otr10", [0.5])
    _runs(results / "runs" / "otr10" / "old", [0.5])
    monkeypatch.setattr(summary, "results_dir", lambda profile: results)
    out = tmp_path / "summary.json"
    assert summary.main(["--profile", "smoke", "--out", str(out)]) == 1
    assert "recorded twice" in one_line_error(capsys)
    assert not out.exists()


def test_claims_on_corrupt_summary(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(claims, "results_dir", lambda profile: tmp_path)
    (tmp_path / "summary.json").write_text("[1, 2")
    assert claims.main(["--profile", "x"]) == 1
    one_line_error(capsys)
    assert not (tmp_path / "claims.md").exists()


def test_bad_arguments_are_usage_errors(capsys):
    for main in (check.main, claims.main, summary.main):
        assert main(["--nope"]) == 2
        one_line_error(capsys)


@pytest.mark.parametrize("modules", [
    # the pipeline
    "pipeline.analysis.summary, pipeline.analysis.check, pipeline.analysis.claims, "
    "pipeline.run.makefile, pipeline.publish.paper_inputs, pipeline.analysis.tables, "
    "pipeline.publish.readme",
    # OTR labelling and IQL's learner read datasets through `contract`, not the simulator
    "otr, otr.cli, otr.labelling, otr.io, iql.learner, iql.data, contract.dataset, "
    "contract.labels",
])
def test_these_import_neither_gymnasium_nor_sapien(modules):
    code = (f"import sys, {modules}; "
            "bad = [m for m in ('gymnasium', 'sapien', 'env') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr


def test_one_stray_record_is_named_with_its_file_and_line(tmp_path):
    """Seed 33 at step 12345 beside ten complete seeds: the error names that record, not a
    long list of "missing" evaluations of every other seed (a negative seed is refused
    before, as a malformed record: tests/reliability/test_committed_runs.py)."""
    _runs(tmp_path / "g", [0.5] * 10, steps=(0, 100, 200))
    append_jsonl(tmp_path / "g" / "seed0.jsonl",
                 [eval_record("m", 33, 12345, np.full(2, 250.0), [500, 500])])
    with pytest.raises(ValueError, match=r"a stray record: replicate 0 seed 33 step 12345 at "
                                         r".*seed0\.jsonl:4"):
        load_group("g", tmp_path / "g")
    # an ordinary gap (one seed's last evaluation missing) still lists what is missing
    _runs(tmp_path / "h", [0.5, 0.6, 0.7], steps=(0, 100, 200))
    lines = (tmp_path / "h" / "seed2.jsonl").read_text().splitlines(keepends=True)
    (tmp_path / "h" / "seed2.jsonl").write_text("".join(lines[:-1]))
    with pytest.raises(ValueError, match=r"missing evaluations .*\(0, 2, 200\)"):
        load_group("h", tmp_path / "h")
