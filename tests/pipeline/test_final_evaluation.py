"""A run's one-off final evaluation (`*.final.jsonl`): read beside the learning curve,
never as a step of it, and refused when it does not fit the group's runs."""

import json

import pytest

from infra.jsonl import dumps
from pipeline.analysis.aggregate import group_summary, load_group
from pipeline.analysis.summary_schema import validate_summary


def record(seed, step, returns, lengths, method="iql"):
    return {"schema": 1, "method": method, "seed": seed, "step": step,
            "returns": returns, "lengths": lengths,
            "normalized_returns": [r / 500 for r in returns]}


def write(path, records):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(dumps(r) + "\n" for r in records))


@pytest.fixture
def run_dir(tmp_path):
    for seed in (100, 101):
        write(tmp_path / f"seeds-{seed}" / "results.jsonl",
              [record(seed, 0, [100.0, 110.0], [500, 500]),
               record(seed, 10, [400.0, 420.0], [500, 500])])
    return tmp_path


def test_final_records_are_read_beside_the_curve(run_dir):
    for seed, length in ((100, 500), (101, 250)):
        write(run_dir / f"seeds-{seed}" / "results.final.jsonl",
              [record(seed, 10, [450.0] * 4, [500, 500, 500, length])])
    g = load_group("g", run_dir, learner="iql")
    assert g.steps == [0, 10] and g.episodes == 2  # the curve is the periodic records' only
    assert g.final_eval.tolist() == [0.9, 0.9] and g.final_eval_full.tolist() == [1.0, 0.75]
    summary = group_summary(g)
    assert summary["final_eval"] == {"episodes": 4, "step": 10, "per_seed": [0.9, 0.9],
                                     "full_length_per_seed": [1.0, 0.75]}
    whole = {"profile": "p", "groups": {"g": {"label": "g", "dir": "g", "kind": "offline",
                                              "learner": "iql", "dataset": None,
                                              "labeller": None, "task": None, **summary}},
             "missing": [], "labelling": {}, "datasets": {}, "dataset_lengths": {}}
    validate_summary(json.loads(json.dumps(whole)), run_dir / "summary.json")


def test_a_group_without_final_records_has_none(run_dir):
    g = load_group("g", run_dir)
    assert g.final_eval is None and "final_eval" not in group_summary(g)


@pytest.mark.parametrize("case, message", [
    ("one run lacks it", "have no final evaluation"),
    ("another step", "evaluates step 5"),
    ("another learner", "not of the group's learner"),
    ("an unknown seed", "a run without periodic records"),
])
def test_final_records_that_do_not_fit_are_refused(run_dir, case, message):
    final = {"one run lacks it": [(100, 10, "iql")],
             "another step": [(100, 10, "iql"), (101, 5, "iql")],
             "another learner": [(100, 10, "iql"), (101, 10, "bc")],
             "an unknown seed": [(100, 10, "iql"), (101, 10, "iql"), (7, 10, "iql")]}[case]
    for i, (seed, step, method) in enumerate(final):
        write(run_dir / f"f{i}" / "results.final.jsonl",
              [record(seed, step, [1.0], [500], method)])
    with pytest.raises(ValueError, match=message):
        load_group("g", run_dir, learner="iql")


def test_a_trained_run_without_its_final_evaluation_is_not_done(run_dir):
    from pipeline.run.status import final_evaluated, reached_steps

    assert reached_steps(run_dir, [100, 101])[0] == {100: 10, 101: 10}
    assert not final_evaluated(run_dir, [100, 101])
    write(run_dir / "seeds-100" / "results.final.jsonl", [record(100, 10, [1.0], [500])])
    assert final_evaluated(run_dir, [100]) and not final_evaluated(run_dir, [100, 101])
