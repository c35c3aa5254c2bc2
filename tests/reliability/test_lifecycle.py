"""infra.run.drive, the one run lifecycle of the offline and online learners, on a fake
trainer: which calls a new, partial, stopped and finished run gets, and in what order."""

from __future__ import annotations

from pathlib import Path

import pytest

from infra.run import RunError, RunInUse, Status, drive, writer_lock

EVAL_STEPS = [0, 10, 20, 30]


class FakeTrainer:
    """A run whose state is a step counter; every call is logged."""

    def __init__(self, root: Path, status: Status = "new", step: int = 0,
                 final_asked: bool = False, fail_at: int | None = None) -> None:
        self.lock = root / ".lock"
        self._status, self.step, self.final_asked = status, step, final_asked
        self.fail_at = fail_at
        self.calls: list[tuple] = []
        self.has_final = False

    def status(self) -> Status:
        self.calls.append(("status",))
        if self._status == "foreign":
            raise RunError("another run's folder")
        return self._status

    def committed_step(self) -> int:
        self.calls.append(("committed_step",))
        return self.step

    def final_missing(self) -> bool:
        return self.final_asked and not self.has_final

    def done(self) -> dict:
        self.calls.append(("done",))
        return {"done": True}

    def open(self, status: Status) -> int:
        self.calls.append(("open", status))
        return self.step

    def train(self, step: int, target: int) -> None:
        assert step == self.step
        if target == self.fail_at:
            raise RuntimeError("diverged")
        self.calls.append(("train", step, target))
        self.step = target

    def commit(self, step: int) -> None:
        self.calls.append(("commit", step))

    def close(self) -> None:
        self.calls.append(("close",))

    def final(self) -> None:
        self.calls.append(("final",))
        self.has_final = True

    def stopped(self, step: int) -> dict:
        self.calls.append(("stopped", step))
        return {"stopped_at": step}

    def finish(self) -> dict:
        self.calls.append(("finish",))
        return {"finished": True}


def test_a_new_run_commits_every_evaluation_then_its_final_evaluation(tmp_path):
    t = FakeTrainer(tmp_path, final_asked=True)
    assert drive(t, EVAL_STEPS, 30) == {"finished": True}
    assert t.calls == [("status",), ("status",), ("open", "new"), ("commit", 0),
                       ("train", 0, 10), ("commit", 10), ("train", 10, 20), ("commit", 20),
                       ("train", 20, 30), ("commit", 30), ("close",), ("final",), ("finish",)]


def test_a_partial_run_resumes_after_its_checkpoint_without_committing_step_0(tmp_path):
    t = FakeTrainer(tmp_path, "partial", step=20)
    drive(t, EVAL_STEPS, 30)
    assert t.calls[2:] == [("open", "partial"), ("train", 20, 30), ("commit", 30),
                           ("close",), ("finish",)]


def test_stop_at_leaves_the_run_partial_and_a_run_past_it_untouched(tmp_path):
    t = FakeTrainer(tmp_path)
    assert drive(t, EVAL_STEPS, 30, stop_at=10) == {"stopped_at": 10}
    assert ("train", 10, 20) not in t.calls and t.calls[-1] == ("stopped", 10)
    past = FakeTrainer(tmp_path, "partial", step=20)
    assert drive(past, EVAL_STEPS, 30, stop_at=10) == {"stopped_at": 20}
    assert not any(c[0] in ("open", "train", "commit") for c in past.calls)
    assert ("committed_step",) in past.calls  # its records are checked all the same


def test_a_finished_run_is_left_alone_unless_its_final_evaluation_is_missing(tmp_path):
    t = FakeTrainer(tmp_path, "done", step=30)
    assert drive(t, EVAL_STEPS, 30) == {"done": True}
    assert not any(c[0] in ("open", "train", "commit", "final") for c in t.calls)
    missing = FakeTrainer(tmp_path, "done", step=30, final_asked=True)
    drive(missing, EVAL_STEPS, 30)
    assert missing.calls[2:] == [("open", "done"), ("close",), ("final",), ("finish",)]


def test_a_failure_still_closes_and_skips_the_final_evaluation(tmp_path):
    t = FakeTrainer(tmp_path, final_asked=True, fail_at=20)
    with pytest.raises(RuntimeError, match="diverged"):
        drive(t, EVAL_STEPS, 30)
    assert t.calls[-1] == ("close",) and ("final",) not in t.calls


def test_a_foreign_folder_is_refused_before_the_lock_file_exists(tmp_path):
    t = FakeTrainer(tmp_path / "run", "foreign")  # type: ignore[arg-type]
    with pytest.raises(RunError, match="another run"):
        drive(t, EVAL_STEPS, 30)
    assert not (tmp_path / "run").exists()


def test_a_run_held_by_another_writer_is_refused(tmp_path):
    t = FakeTrainer(tmp_path)
    with writer_lock(t.lock), pytest.raises(RunInUse):
        drive(t, EVAL_STEPS, 30)
    assert ("open", "new") not in t.calls


def test_stop_at_must_be_an_evaluation_step(tmp_path):
    with pytest.raises(ValueError, match="not an evaluation step"):
        drive(FakeTrainer(tmp_path), EVAL_STEPS, 30, stop_at=15)
