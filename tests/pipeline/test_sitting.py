"""A sitting's choice of stages: those that can start, longest first, that end in time."""

import datetime as dt
import time
from pathlib import Path

import pytest

from infra.cli import UsageError
from pipeline.grid.stage_spec import StageSpec
from pipeline.run import sitting, status
from pipeline.run.status import StageState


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


def test_stages_take_the_threads_their_learner_keeps_busy():
    """An IQL stage (one vectorised program on every thread) runs alone on the sitting's
    threads; online stages (one process per seed) run side by side; a long stage that does
    not fit is waited for, not overtaken by a shorter one."""
    from pipeline.grid.experiments import load_grid
    from pipeline.grid.kinds import OFFLINE, ONLINE, REFERENCE, threads

    assert [threads(OFFLINE, 2, 2), threads(ONLINE, 1, 2), threads(ONLINE, 3, 2),
            threads(REFERENCE, 10, 2), threads(None, 0, 2)] == [2, 1, 2, 1, 1]
    iql, sac, ddpg = (_state(k, seeds, 0, 100, "to run", m) for k, seeds, m in
                      (("iql", (0, 1), 60), ("sac", (0,), 40), ("ddpg", (0,), 30)))
    width = {"iql": 2, "sac": 1, "ddpg": 1}

    def need(state):
        return width[state.stage.key]

    states = [iql, sac, ddpg]
    assert [s.stage.key for s in sitting.pick(states, set(), 1000, 2, threads=need)] == ["iql"]
    assert [s.stage.key for s in sitting.pick(states, {"iql"}, 1000, 0, threads=need)] == []
    assert [s.stage.key for s in sitting.pick(states, set(), 50, 2, threads=need)] == [
        "sac", "ddpg"]
    assert [s.stage.key for s in sitting.pick(states, {"sac"}, 1000, 1, threads=need)] == []
    grid = load_grid()
    of = status.stage_threads(grid, 2)
    group = _in_group(iql, "otr10_authors")
    assert of(group) == 2 and of(_in_group(sac, "sac_dex_authors")) == 1


def _in_group(state, group):
    import dataclasses

    return dataclasses.replace(state, stage=dataclasses.replace(state.stage, group=group))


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


def test_the_status_wall_clock_counts_each_stages_threads():
    """An IQL stage's hour on both threads is an hour; two online hours side by side are one."""
    iql, sac, ddpg = (_state(k, seeds, 0, 100, "to run", 60) for k, seeds in
                      (("iql", (0, 1)), ("sac", (0,)), ("ddpg", (0,))))
    width = {"iql": 2, "sac": 1, "ddpg": 1}
    text = status.report([iql, sac, ddpg], "p", 45, 2, threads_of=lambda s: width[s.stage.key])
    assert "180 min of stage time, about 120 min on 2 threads (2.0 h;" in text


def test_a_stage_runs_niced_in_a_session_that_is_niced_too(tmp_path):
    """A stage's own niceness ranks it only within its session where Linux shares CPU time
    between sessions first (autogroup), so its new session is given the niceness as well."""
    import os
    import sys

    process = sitting.start_stage([sys.executable, "-c", "import time; time.sleep(30)"],
                                  tmp_path / "log")
    try:
        for _ in range(100):  # until nice has exec'd the child
            if Path(f"/proc/{process.pid}/comm").read_text().strip() != "nice":
                break
            time.sleep(0.05)
        assert os.getpriority(os.PRIO_PROCESS, process.pid) == sitting.STAGE_NICE
        autogroup = Path(f"/proc/{process.pid}/autogroup")
        if autogroup.exists():
            assert autogroup.read_text().split()[-1] == str(sitting.STAGE_NICE)
    finally:
        sitting.stop_stages({"x": (process, None)})
