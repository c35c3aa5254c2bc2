"""Aggregation, claims verdicts and the tolerance check (a perturbed value must fail)."""

import copy
import json
import tomllib

import numpy as np
import pytest

from env.evaluation import eval_record
from infra.jsonl import append_jsonl
from infra.seeds import parse_seed_list
from pipeline.aggregate import group_summary, load_group
from pipeline.check import TOLERANCES, compare
from pipeline.grid import budget
from pipeline.profiles import load_profile
from pipeline.stats import iqm, summarise


def write_group(directory, finals, steps=(0, 100, 200), method="m"):
    for seed, final in enumerate(finals):
        for k, step in enumerate(steps):
            score = final * (k + 1) / len(steps)
            returns = np.full(4, score * 500) + np.arange(4)
            append_jsonl(directory / f"seed{seed}.jsonl",
                         [eval_record(method, seed, step, returns, [500, 500, 400, 500])])


@pytest.fixture
def summary(tmp_path):
    groups = {}
    for name, finals in {"otr10": np.linspace(0.7, 0.9, 10), "zero": [0.4, 0.41]}.items():
        write_group(tmp_path / name, finals)
        kind = "reference" if name == "zero" else "offline"
        groups[name] = {"kind": kind, **group_summary(load_group(name, tmp_path / name))}
    return {"groups": groups, "labelling": {},
            "datasets": {"square-mixed-v1": {"experts": [0.95, 0.94]}}}


def tolerances():
    with TOLERANCES.open("rb") as handle:
        return tomllib.load(handle)


def test_group_summary_values(summary):
    g = summary["groups"]["otr10"]
    expected = np.linspace(0.7, 0.9, 10) + 1.5 / 500
    np.testing.assert_allclose(g["final_per_seed"], expected)
    assert g["final"]["mean"] == pytest.approx(expected.mean())
    assert g["final_full_length"] == pytest.approx(0.75)
    assert g["curve"]["steps"] == [0, 100, 200]


def test_iqm_of_ten_is_mean_of_middle_six():
    values = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 100.0])
    assert iqm(values) == pytest.approx(np.mean(values[2:8]))
    s = summarise(values)
    assert s["mean_ci_low"] <= s["mean"] <= s["mean_ci_high"]


def test_check_passes_on_identical_and_fails_on_perturbed(summary):
    tol = tolerances()
    assert compare(summary, copy.deepcopy(summary), tol) == []
    stored = copy.deepcopy(summary)
    stored["groups"]["otr10"]["final"]["mean"] += 0.3
    assert any("otr10 final mean" in f for f in compare(summary, stored, tol))
    stored = copy.deepcopy(summary)
    stored["groups"]["zero"]["final_per_seed"][1] += 1e-3
    assert any("zero.final_per_seed[1]" in f for f in compare(summary, stored, tol))
    stored = copy.deepcopy(summary)
    stored["datasets"]["square-mixed-v1"]["experts"][0] += 1e-4
    assert any("datasets.square-mixed-v1.experts[0]" in f for f in compare(summary, stored, tol))
    stored = copy.deepcopy(summary)
    del stored["groups"]["zero"]
    assert any("not in the stored" in f for f in compare(summary, stored, tol))


def test_profiles_file():
    for name in ("smoke", "standard", "paper"):
        profile = load_profile(name)
        for b in profile["budgets"]:
            assert budget(profile, b).seed_list
    assert load_profile("paper")["budgets"]["headline"]["steps"] == 1_000_000
    assert len(budget(load_profile("standard"), "headline").seed_list) == 10
    with pytest.raises(KeyError):
        load_profile("nope")
    with pytest.raises(ValueError):
        parse_seed_list("5-2")


def test_summary_json_roundtrip(summary, tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(summary))
    assert compare(json.loads(path.read_text()), summary, tolerances()) == []


def test_stored_standard_check_fails_on_a_shift_of_the_smallest_claimed_gap():
    """A shift of OTR's curve by the demos-marginal margin (the smallest gap a claim uses)
    must fail the check of the stored standard results."""
    from infra.jsonl import read_json
    from infra.paths import stored_dir

    stored = read_json(stored_dir("standard") / "summary.json")
    g = stored["groups"]
    margin = 0.25 * (g["true_reward"]["final"]["mean"] - g["bc"]["final"]["mean"])
    ours = copy.deepcopy(stored)
    shifted = ours["groups"]["otr10"]
    shifted["final"]["mean"] -= margin
    shifted["curve"]["mean"] = [m - margin for m in shifted["curve"]["mean"]]
    failures = compare(ours, stored, tolerances())
    assert any("otr10 final mean" in f for f in failures)
    assert compare(copy.deepcopy(stored), stored, tolerances()) == []
