"""A sitting's choice of stages: those that can start, longest first, that end in time."""

import datetime as dt

import pytest

from infra.cli import UsageError
from pipeline import sitting
from pipeline.stage_spec import StageSpec
from pipeline.status import StageState


def _state(key, seeds, start, end, state, minutes):
    spec = StageSpec(key=key, kind="run", targets=(f"{key}.done",), inputs=(), argv=("-m", "x"),
                     entry="x", group="g", seeds=seeds, run_dir=f"runs/{key}")
    return StageState(spec, start, end, -1, state, None if minutes is None else minutes * 60)


def test_only_stages_that_can_start_and_end_in_time_are_picked():
    states = [_state("a1", (0,), 0, 100, "done", 0), _state("a2", (0,), 100, 200, "to run", 30),
              _state("b1", (1,), 0, 100, "to run", 40), _state("b2", (1,), 100, 200, "to run", 30),
              _state("c1", (2,), 0, 100, "to run", 10), _state("d1", (3,), 0, 100, "to run", None)]
    keys = [s.stage.key for s in sitting.pick(states, set(), minutes_left=1000, slots=3)]
    assert keys == ["b1", "a2", "c1"]  # longest first; b2 waits for b1; no estimate: never
    assert [s.stage.key for s in sitting.pick(states, {"b1"}, 1000, 2)] == ["a2", "c1"]
    assert [s.stage.key for s in sitting.pick(states, set(), 35, 2)] == ["a2", "c1"]
    assert [s.stage.key for s in sitting.pick(states, set(), 35, 1, pace=0.5)] == ["b1"]
    assert sitting.pick(states, set(), 5, 2) == [] and sitting.pick(states, set(), 1000, 0) == []


def test_the_deadline_is_the_next_such_time():
    now = dt.datetime(2026, 12, 18, 11, 0)
    assert sitting.deadline("12:50", now) == dt.datetime(2026, 12, 18, 12, 50)
    assert sitting.deadline("10:00", now) == dt.datetime(2026, 12, 19, 10, 0)
    with pytest.raises(UsageError, match="expected HH:MM"):
        sitting.deadline("noon", now)


def test_a_profile_that_is_not_resumable_is_refused(capsys):
    assert sitting.main(["--profile", "tiny", "--until", "12:00"]) == 2
    assert "not resumable" in capsys.readouterr().err


def test_a_finished_stage_waits_for_its_runs_later_stage_only():
    def spec_state(key, run_dir, state):
        spec = StageSpec(key=key, kind="run", targets=(f"{key}.done",), inputs=(),
                         argv=("-m", "x"), entry="x", group="g", seeds=(0,), run_dir=run_dir)
        return StageState(spec, 0, 100, -1, state, 0)

    first, second = spec_state("r1", "runs/r", "done"), spec_state("r2", "runs/r", "to run")
    other = spec_state("s1", "runs/s", "done")
    assert sitting.later_stage_pending(first, [first, second, other])
    assert not sitting.later_stage_pending(other, [first, second, other])
    done_second = spec_state("r2", "runs/r", "done")
    assert not sitting.later_stage_pending(done_second, [first, done_second])
