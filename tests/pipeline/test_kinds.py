"""What a learner or labeller kind means lives in pipeline.grid.kinds and nowhere else."""

from __future__ import annotations

import re

import pytest

from infra.paths import ROOT
from pipeline.grid.experiments import load_grid
from pipeline.grid.kinds import (
    LABELLER_KINDS,
    LEARNER_KINDS,
    OFFLINE,
    ONLINE,
    REFERENCE,
    group_kind,
    learner_kind,
    processes,
)

KIND_NAMES = "|".join([*LEARNER_KINDS, *LABELLER_KINDS])
# a comparison of a value with a kind's name: == "online", != "otr", in ("offline", ...)
NAME_TEST = re.compile(rf"""(==|!=)\s*["']({KIND_NAMES})["']|\bin\s*\(\s*["']({KIND_NAMES})["']""")


def test_every_kind_of_the_grid_is_in_the_table():
    grid = load_grid()
    assert {row.kind for row in grid.learners.values()} <= set(LEARNER_KINDS)
    assert {row.kind for row in grid.labellers.values()} <= set(LABELLER_KINDS)


def test_no_module_tests_a_kind_by_its_name():
    sources = [*ROOT.glob("pipeline/**/*.py"), *ROOT.glob("benchmarks/*.py")]
    found = [f"{path.relative_to(ROOT)}:{number}: {line.strip()}"
             for path in sources if path.name != "kinds.py"
             for number, line in enumerate(path.read_text().splitlines(), 1)
             if NAME_TEST.search(line)]
    assert found == []


def test_the_pattern_finds_a_kind_test():
    assert NAME_TEST.search('if g.kind == "offline":')
    assert NAME_TEST.search("if kind in ('otr', 'constant'):")
    assert not NAME_TEST.search('if s.kind == "run":')


def test_kinds_answer_what_the_stages_and_estimates_ask():
    assert OFFLINE.reads_data and OFFLINE.vectorised_seeds and OFFLINE.accelerated
    assert ONLINE.learns_online and ONLINE.nested_out and not ONLINE.reads_data
    assert not REFERENCE.trains and REFERENCE.config is None
    assert processes(OFFLINE, 5) == 1 and processes(ONLINE, 5) == 5
    assert processes(REFERENCE, 5) == 1
    assert (OFFLINE.step_unit, ONLINE.step_abbrev) == ("gradient steps", "env.")
    assert group_kind({"kind": "online"}) is ONLINE
    with pytest.raises(KeyError, match="unknown learner kind 'tabular'"):
        learner_kind("tabular")
    assert [k for k, v in LABELLER_KINDS.items() if v.writes_labels] == ["otr", "constant"]


def test_a_second_offline_learner_gets_its_own_controls_not_iqls():
    """The regime tables pair a tested group with controls of its own learner (and BC,
    which learns from no reward): another learner's constant-reward group is not IQL's
    control, and IQL's is not the other learner's."""
    import copy

    from pipeline.analysis.tables import regime_controls
    from pipeline.grid.experiments import parse_grid
    from tests.pipeline.test_grid import grid_data

    data = copy.deepcopy(grid_data())
    data["learners"]["td3bc"] = {**data["learners"]["iql"], "description": "another"}
    base = {"dataset": "square-mixed-v1", "learner": "td3bc", "budget": "control"}
    data["groups"] += [{"name": "otr10_td3bc", "labeller": "otr10", **base},
                       {"name": "constant_td3bc", "labeller": "constant", **base}]
    controls = {(ds, g): c for ds, g, c in regime_controls(parse_grid(data))}
    iql = controls[("square-mixed-v1", "otr10")]
    other = controls[("square-mixed-v1", "otr10_td3bc")]
    assert "constant" in iql and "constant_td3bc" not in iql
    assert other[0] == "constant_td3bc" and "constant" not in other and "bc" in other
