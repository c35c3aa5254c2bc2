"""Aggregation, claims verdicts and the tolerance check (a perturbed value must fail)."""

import copy
import json
import tomllib

import numpy as np
import pytest

from env.evaluation import eval_record
from infra.jsonl import append_jsonl
from infra.seeds import parse_seed_list
from pipeline.analysis.aggregate import group_summary, load_group
from pipeline.analysis.check import TOLERANCES, compare
from pipeline.analysis.stats import iqm, summarise
from pipeline.grid.experiments import budget
from pipeline.grid.profiles import load_profile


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
    # the fixed 4-point margin of "marginal" in normalised return
    margin = 0.04 * (g["expert"]["final"]["mean"] - g["zero"]["final"]["mean"])
    ours = copy.deepcopy(stored)
    shifted = ours["groups"]["otr10"]
    shifted["final"]["mean"] -= margin
    shifted["curve"]["mean"] = [m - margin for m in shifted["curve"]["mean"]]
    failures = compare(ours, stored, tolerances())
    assert any("otr10 final mean" in f for f in failures)
    assert compare(copy.deepcopy(stored), stored, tolerances()) == []


def test_replay_datasets_are_compared_like_training(summary):
    """A replay dataset (SAC's training history) need not repeat across machines: its
    demonstrations must, its unlabeled mean return within the training allowance, its labels
    by presence only; a mixture dataset stays exact."""
    from pipeline.analysis.check import trained_datasets
    from pipeline.grid.experiments import load_grid

    rng = np.random.default_rng(0)
    unlabeled = (0.5 + 0.1 * rng.standard_normal(12)).tolist()
    stored = copy.deepcopy(summary)
    stored["datasets"]["square-replay-v1-r1"] = {"experts": [0.95], "unlabeled": unlabeled}
    stored["labelling"]["square-replay-v1-r1/otr10"] = {"rewards": {"mean": 4.6}}
    trained = trained_datasets(list(stored["datasets"]), load_grid())
    assert trained == {"square-replay-v1-r1"}
    ours = copy.deepcopy(stored)
    ours["datasets"]["square-replay-v1-r1"]["unlabeled"] = [u + 0.01 for u in unlabeled[:11]]
    ours["labelling"]["square-replay-v1-r1/otr10"] = {"rewards": {"mean": 4.5}}
    assert compare(ours, stored, tolerances(), trained) == []
    assert compare(ours, stored, tolerances()) != []  # treated as deterministic: fails
    far = copy.deepcopy(ours)
    far["datasets"]["square-replay-v1-r1"]["unlabeled"] = [u + 0.3 for u in unlabeled]
    assert any("unlabeled mean return" in f for f in compare(far, stored, tolerances(), trained))
    moved = copy.deepcopy(ours)
    moved["datasets"]["square-replay-v1-r1"]["experts"] = [0.94]
    assert any("replay-v1-r1.experts[0]" in f for f in compare(moved, stored, tolerances(),
                                                                trained))
    gone = copy.deepcopy(ours)
    del gone["labelling"]["square-replay-v1-r1/otr10"]
    assert any("missing" in f for f in compare(gone, stored, tolerances(), trained))
    mixture = copy.deepcopy(ours)
    mixture["datasets"]["square-mixed-v1"]["experts"] = [0.95, 0.93]
    assert any("square-mixed-v1.experts[1]" in f for f in compare(mixture, stored,
                                                                   tolerances(), trained))


def _shift(group: dict, by: float) -> None:
    """Every final and curve value of a group summary after step 0 moved by `by`."""
    group["final"]["mean"] += by
    group["curve"]["mean"] = [m + (by if j else 0.0) for j, m in enumerate(group["curve"]["mean"])]
    group["curve_per_seed"] = [[v + (by if j else 0.0) for j, v in enumerate(row)]
                               for row in group["curve_per_seed"]]
    for key in ("final_per_seed", "final_per_dataset"):
        if key in group:
            group[key] = [v + by for v in group[key]]


def test_a_reversed_small_effect_passes_the_numbers_but_fails_the_verdicts():
    """OTR − constant on the authors' task is +0.017: moving OTR down and the constant reward
    up by 0.0105 each reverses it while every number stays within the training allowance; the
    verdict check catches it."""
    from infra.jsonl import read_json
    from infra.paths import stored_dir
    from pipeline.analysis.check import verdict_failures

    stored = read_json(stored_dir("standard") / "summary.json")
    ours = copy.deepcopy(stored)
    _shift(ours["groups"]["otr10_authors"], -0.0105)
    _shift(ours["groups"]["constant_authors"], 0.0105)
    assert compare(ours, stored, tolerances()) == []  # within the numeric allowances
    failures = verdict_failures(ours, stored, "standard")
    assert "claim otr_beats_constant_authors: verdict 'does not hold', stored 'holds'" in failures
    assert verdict_failures(copy.deepcopy(stored), stored, "standard") == []
