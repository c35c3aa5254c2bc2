"""pipeline.run.stage_graph: needs from inputs and targets, prerequisites, staleness, and running
stages once what they need is done."""

from __future__ import annotations

import threading

import pytest

from pipeline.grid.stage_spec import StageSpec
from pipeline.run.stage_graph import (
    GraphError,
    run_when_ready,
    stage_needs,
    stale_keys,
    with_prerequisites,
)


def spec(key: str, inputs: tuple[str, ...] = (), targets: tuple[str, ...] = ()) -> StageSpec:
    return StageSpec(key, "data", targets or (f"{key}.out",), inputs, ("-m", "x"), "x")


STAGES = [spec("data"), spec("label", ("data.out", "demos.npz")),
          spec("run", ("label.out",)), spec("other")]
NEEDS = stage_needs(STAGES)


def test_needs_are_the_stages_that_make_the_inputs_and_committed_files_need_none():
    assert NEEDS == {"data": (), "label": ("data",), "run": ("label",), "other": ()}


def test_prerequisites_are_followed_transitively():
    assert with_prerequisites(["run"], NEEDS) == {"run", "label", "data"}
    assert with_prerequisites(["other"], NEEDS) == {"other"}


def test_a_stage_after_a_stale_one_is_stale_though_fresh_itself():
    assert stale_keys(list(NEEDS), NEEDS, lambda key: key != "data") == {"data", "label", "run"}
    assert stale_keys(list(NEEDS), NEEDS, lambda key: True) == set()


def test_stages_run_only_after_what_they_need():
    finished: list[str] = []
    lock = threading.Lock()

    def run(key: str) -> None:
        with lock:
            assert all(n in finished for n in NEEDS[key]), key
            finished.append(key)

    run_when_ready(list(NEEDS), NEEDS, 2, run)
    assert sorted(finished) == sorted(NEEDS)


def test_a_failure_is_raised_and_what_needs_it_never_runs():
    ran: list[str] = []

    def run(key: str) -> None:
        if key == "label":
            raise RuntimeError("label failed")
        ran.append(key)

    with pytest.raises(RuntimeError, match="label failed"):
        run_when_ready(["data", "label", "run"], NEEDS, 1, run)
    assert "run" not in ran


def test_stages_that_wait_for_each_other_are_refused():
    loop = {"a": ("b",), "b": ("a",)}
    with pytest.raises(GraphError, match="wait for each other"):
        run_when_ready(["a", "b"], loop, 2, lambda key: None)
