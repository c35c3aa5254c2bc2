"""A summary with a null, a string or a missing key is one line naming the file and the key
in every tool that reads one (check, claims, report inputs), never a traceback."""

from __future__ import annotations

import copy
import json
import re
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
    run = subprocess.run([sys.executable, "-m", "pipeline.analysis.check", "--profile", "standard",
                          "--summary", str(path)], cwd=ROOT, capture_output=True, text=True)
    err = run.stderr.strip()
    assert run.returncode == 1 and err.startswith("error: ") and "\n" not in err, err
    assert key in err and str(path) in err and "Traceback" not in err


def test_claims_and_report_inputs_validate_the_summary_they_read(tmp_path, monkeypatch,
                                                                  capsys):
    from pipeline.analysis import claims

    summary = copy.deepcopy(STORED)
    _null(summary)
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    monkeypatch.setattr(claims, "results_dir", lambda profile: tmp_path)
    assert claims.main(["--profile", "standard"]) == 1
    err = capsys.readouterr().err.strip()
    assert "groups.otr10.final.mean must be" in err and "\n" not in err
    from pipeline.analysis.summary_schema import read_summary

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
    from pipeline.analysis import check

    stored = copy.deepcopy(STORED)
    spoil(stored)
    _write(tmp_path, "summary.json", stored)
    ours = _write(tmp_path, "ours.json", STORED)
    monkeypatch.setattr(check, "stored_dir", lambda profile: tmp_path)
    assert check.main(["--profile", "standard", "--summary", str(ours)]) == 1
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err


def test_check_fails_on_changed_dataset_lengths():
    from pipeline.analysis.check import compare, load_tolerances

    stored = copy.deepcopy(STORED)
    name = next(iter(stored["dataset_lengths"]))
    stored["dataset_lengths"][name]["unlabeled"] = stored["dataset_lengths"][name][
        "unlabeled"][:-1]
    failures = compare(copy.deepcopy(STORED), stored, load_tolerances())
    assert any("dataset_lengths" in f for f in failures)


def _group_with_replicates(summary: dict) -> str:
    return next(name for name, g in summary["groups"].items() if "replicates" in g)


def _raise_one_final(s):
    s["groups"]["otr10"]["final_per_seed"][0] += 0.2  # a claim's unit, faked


def _raise_final_mean(s):
    s["groups"]["sac"]["final"]["mean"] += 0.05


def _raise_curve_iqm(s):
    s["groups"]["bc"]["curve"]["iqm"][-1] += 0.01


def _change_final_length(s):
    s["groups"]["otr10"]["final_length_mean"] += 5.0


def _change_full_length(s):
    s["groups"]["otr10"]["final_full_length"] = 1.0 - s["groups"]["otr10"]["final_full_length"] / 2


def _change_per_dataset(s):
    s["groups"][_group_with_replicates(s)]["final_per_dataset"][0] += 0.1


@pytest.mark.parametrize("spoil, message", [
    (_raise_one_final, "final_per_seed differs"),
    (_raise_final_mean, "final (n, mean, iqm) differs"),
    (_raise_curve_iqm, "curve.iqm differs"),
    (_change_final_length, "final_length_mean differs"),
    (_change_full_length, "final_full_length differs"),
    (_change_per_dataset, "final_per_dataset differs"),
])
def test_a_derived_number_its_seeds_contradict_is_refused(tmp_path, spoil, message):
    """A summary is read only if its finals, curve statistics and lengths are the ones its
    per-seed values give: a hand-edited statistic never reaches a claim."""
    from infra.cli import InputError
    from pipeline.analysis.summary_schema import validate_summary

    validate_summary(copy.deepcopy(STORED), tmp_path / "summary.json")  # as stored: fine
    summary = copy.deepcopy(STORED)
    spoil(summary)
    with pytest.raises(InputError, match=re.escape(message)) as error:
        validate_summary(summary, tmp_path / "summary.json")
    assert str(tmp_path / "summary.json") in str(error.value)
