"""A summary with a null, a string or a missing key is one line naming the file and the key
in every tool that reads one (check, claims, report inputs), never a traceback."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import pytest

from infra.paths import ROOT

STORED = json.loads((ROOT / "results/stored/standard/summary.json").read_text())


def _null(s):
    s["groups"]["otr10"]["final"]["mean"] = None


def _string(s):
    s["groups"]["sac"]["final_step"] = "5000"


def _missing(s):
    del s["groups"]["bc"]["curve"]


def _ragged(s):
    s["groups"]["otr10"]["curve_per_seed"][0] = s["groups"]["otr10"]["curve_per_seed"][0][:-1]


@pytest.mark.parametrize("spoil, key", [
    (_null, "groups.otr10.final.mean"), (_string, "groups.sac.final_step"),
    (_missing, "groups.bc.curve is missing"), (_ragged, "groups.otr10.curve_per_seed"),
    (lambda s: s.pop("labelling"), "labelling is missing"),
])
def test_a_malformed_summary_is_one_line_in_check(tmp_path, spoil, key):
    summary = copy.deepcopy(STORED)
    spoil(summary)
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(summary))
    run = subprocess.run([sys.executable, "-m", "pipeline.check", "--profile", "standard",
                          "--summary", str(path)], cwd=ROOT, capture_output=True, text=True)
    err = run.stderr.strip()
    assert run.returncode == 1 and err.startswith("error: ") and "\n" not in err, err
    assert key in err and str(path) in err and "Traceback" not in err


def test_claims_and_report_inputs_validate_the_summary_they_read(tmp_path, monkeypatch,
                                                                  capsys):
    from pipeline import claims

    summary = copy.deepcopy(STORED)
    _null(summary)
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    monkeypatch.setattr(claims, "results_dir", lambda profile: tmp_path)
    assert claims.main(["--profile", "standard"]) == 1
    err = capsys.readouterr().err.strip()
    assert "groups.otr10.final.mean must be" in err and "\n" not in err
    from pipeline.summary_schema import read_summary

    with pytest.raises(Exception, match="groups.otr10.final.mean"):
        read_summary(tmp_path / "summary.json")


def _write(tmp_path, name, summary):
    path = tmp_path / name
    path.write_text(json.dumps(summary))
    return path


@pytest.mark.parametrize("spoil, words", [
    (lambda s: s.update(profile="smoke"), "is of profile 'smoke', not 'standard'"),
    (lambda s: s.update(extra={"x": 1}), "unknown section 'extra'"),
    (lambda s: s["groups"]["otr10"]["curve_per_seed"].pop(), "curves for 10 seeds"),
])
def test_check_fails_on_a_stored_summary_it_cannot_compare_whole(tmp_path, monkeypatch,
                                                                 capsys, spoil, words):
    from pipeline import check

    stored = copy.deepcopy(STORED)
    spoil(stored)
    _write(tmp_path, "summary.json", stored)
    ours = _write(tmp_path, "ours.json", STORED)
    monkeypatch.setattr(check, "stored_dir", lambda profile: tmp_path)
    assert check.main(["--profile", "standard", "--summary", str(ours)]) == 1
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err


def test_check_fails_on_changed_dataset_lengths():
    from pipeline.check import compare, load_tolerances

    stored = copy.deepcopy(STORED)
    name = next(iter(stored["dataset_lengths"]))
    stored["dataset_lengths"][name]["unlabeled"] = stored["dataset_lengths"][name][
        "unlabeled"][:-1]
    failures = compare(copy.deepcopy(STORED), stored, load_tolerances())
    assert any("dataset_lengths" in f for f in failures)
