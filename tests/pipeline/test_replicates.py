"""A group's runs may span dataset replicates (d<r>/ folders) and seed chunks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.analysis.aggregate import final_units, group_summary, load_group
from pipeline.analysis.stats import difference_ci


def _write(path, seeds, final, steps=(0, 1000)):
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as handle:
        for seed in seeds:
            for step in steps:
                value = final + 0.01 * seed if step == steps[-1] else 0.1
                handle.write(json.dumps({"seed": seed, "step": step, "lengths": [500, 500],
                                         "normalized_returns": [value, value]}) + "\n")


def test_replicate_folders_are_separate_runs(tmp_path):
    for rep, final in enumerate((0.5, 0.6, 0.7)):
        _write(tmp_path / f"d{rep}" / "results.jsonl", (0, 1), final)
    group = load_group("g", tmp_path)
    assert group.runs == [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)]
    summary = group_summary(group)
    np.testing.assert_allclose(summary["final_per_dataset"], [0.505, 0.605, 0.705])
    values, ids, over = final_units(summary)
    assert ids == [0, 1, 2] and over == "dataset seeds"
    np.testing.assert_allclose(values, [0.505, 0.605, 0.705])


def test_seed_chunks_merge_into_one_replicate(tmp_path):
    _write(tmp_path / "seeds-0-1" / "results.jsonl", (0, 1), 0.5)
    _write(tmp_path / "seeds-2-3" / "results.jsonl", (2, 3), 0.5)
    group = load_group("g", tmp_path)
    assert group.seeds == [0, 1, 2, 3] and group.replicates is None
    summary = group_summary(group)
    assert "replicates" not in summary
    assert final_units(summary)[2] == "training seeds"


def test_chunks_inside_a_replicate(tmp_path):
    _write(tmp_path / "d1" / "seeds-0-0" / "results.jsonl", (0,), 0.5)
    _write(tmp_path / "d1" / "seeds-1-1" / "results.jsonl", (1,), 0.5)
    _write(tmp_path / "d0" / "results.jsonl", (0, 1), 0.4)
    assert load_group("g", tmp_path).runs == [(0, 0), (0, 1), (1, 0), (1, 1)]


def test_the_same_run_twice_is_refused(tmp_path):
    _write(tmp_path / "d0" / "results.jsonl", (0,), 0.5)
    _write(tmp_path / "d0" / "seeds-0-0" / "results.jsonl", (0,), 0.5)
    with pytest.raises(ValueError, match="replicate 0 seed 0 step 0 recorded twice"):
        load_group("g", tmp_path)


def test_dataset_level_difference_pairs_replicates(tmp_path):
    for rep, (a, b) in enumerate(((0.5, 0.4), (0.7, 0.61), (0.6, 0.52))):
        _write(tmp_path / "a" / f"d{rep}" / "r.jsonl", (0, 1), a)
        _write(tmp_path / "b" / f"d{rep}" / "r.jsonl", (0, 1), b)
    ga, gb = (group_summary(load_group(n, tmp_path / n)) for n in "ab")
    (xa, ia, _), (xb, ib, _) = final_units(ga), final_units(gb)
    d, low, high, how = difference_ci(xa, xb, ia, ib)
    assert how == "paired t" and d == pytest.approx(0.09)
    assert low < 0.09 < high  # three paired differences 0.10, 0.09, 0.08


def test_a_record_of_another_learner_is_refused(tmp_path):
    _write(tmp_path / "seeds-0-0" / "results.jsonl", (0,), 0.5)
    path = tmp_path / "seeds-1-1" / "results.jsonl"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"seed": 1, "step": 0, "lengths": [500], "method": "sac",
                                "normalized_returns": [0.5]}) + "\n")
    with pytest.raises(ValueError, match="record of None, not of the group's learner 'sac'"):
        load_group("g", tmp_path, learner="sac")  # the first file names no method
    with pytest.raises(ValueError, match="record of 'sac', not of the group's learner 'iql'"):
        load_group("g", tmp_path / "seeds-1-1", learner="iql")
    assert load_group("g", tmp_path / "seeds-1-1", learner="sac").seeds == [1]
