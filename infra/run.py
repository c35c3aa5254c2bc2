"""The lifecycle every training run shares: a settings file checked on resume, one writer at a
time (an flock), JSON-lines records cut back to the last checkpoint, one status vocabulary,
one-line errors for corrupt files, and provenance (time, machine) beside the results.

A run is described by `RunFiles`: the folder that holds its lock, settings and provenance, and
the records file (which may live elsewhere: SB3 keeps OUT/<method>/seed<k>.jsonl). The
checkpoint format belongs to the learner; `load_or_fail` turns any failure to read it into
one line that names the file and what to do.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, TypeVar

import numpy as np

from infra.atomic import atomic_open, save_json
from infra.cli import InputError
from infra.jsonl import (
    RecordError,
    append_jsonl,
    dumps,
    jsonable,
    non_finite_fields,
    read_json,
    read_jsonl,
)
from infra.timing import Clock

Status = Literal["new", "partial", "done"]
LOCK_FILE = ".lock"
AFRESH = "delete the run folder to start afresh"
T = TypeVar("T")


MAX_EVALUATIONS = 10_000  # per run: each keeps a record per seed in memory and on disk


def check_evaluation_count(steps: int, eval_every: int) -> None:
    """ValueError unless a run of `steps` evaluated every `eval_every` has at most
    MAX_EVALUATIONS evaluations: the bound on the memory a run's records take, checked
    before anything is allocated or written."""
    count = steps // eval_every + 2
    if count > MAX_EVALUATIONS:
        raise ValueError(f"steps {steps:,} with eval_every {eval_every:,} means {count:,} "
                         f"evaluations; at most {MAX_EVALUATIONS:,} (raise eval_every)")


def check_final_episodes(eval_episodes: int, final_episodes: int) -> None:
    """ValueError unless the periodic evaluations' episodes stay clear of the final
    evaluation's (the second half of a run's evaluation block, env.seeds.final_seeds)."""
    if final_episodes and eval_episodes > 500:
        raise ValueError(f"a final evaluation needs eval_episodes <= 500 (its episodes are the "
                         f"second half of the block), got {eval_episodes}")


class RunError(InputError):
    """A run that cannot go on: a corrupt file, other settings, a diverged learner (exit 1)."""


class RunInUse(RunError):
    """Another process holds the run's writer lock."""


class Diverged(RunError):
    """A learner produced non-finite losses, actions or returns."""


@dataclass(frozen=True)
class RunFiles:
    """Where one run keeps its lock, settings, records and provenance."""

    root: Path
    settings: Path
    records: Path
    provenance: Path
    lock: Path

    @classmethod
    def in_folder(cls, root: str | os.PathLike, records: str = "results.jsonl") -> RunFiles:
        """The layout of a run that owns its folder: ROOT/settings.json, ROOT/<records>,
        ROOT/provenance.json and ROOT/.lock."""
        root = Path(root)
        return cls(root, root / "settings.json", root / records, root / "provenance.json",
                   root / LOCK_FILE)


def differences(found: Any, wanted: Any, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two JSON-like dicts."""
    if isinstance(found, dict) and isinstance(wanted, dict):
        out: list[str] = []
        for key in sorted(set(found) | set(wanted)):
            out += differences(found.get(key), wanted.get(key), f"{prefix}{key}.")
        return out
    return [] if found == wanted else [prefix.rstrip(".") or "<settings>"]


def as_json(data: Any) -> Any:
    """`data` as it reads back from JSON (tuples become lists)."""
    return json.loads(json.dumps(data))


def check_settings(found: dict, wanted: dict, where: Path, ignore: Sequence[str] = ()) -> None:
    """RunError listing the differing keys unless the two settings agree (keys in `ignore` are
    provenance only and not compared)."""
    found = {k: v for k, v in found.items() if k not in ignore}
    wanted = {k: v for k, v in as_json(wanted).items() if k not in ignore}
    diff = differences(found, wanted)
    if diff:
        shown = ", ".join(diff[:8]) + (f" and {len(diff) - 8} more" if len(diff) > 8 else "")
        raise RunError(f"{where} holds a run with other settings (differing: {shown}); "
                       f"use another output folder or {AFRESH}")


def settings_digest(settings: dict) -> str:
    """The sha256 of a run's settings (as JSON with sorted keys): what a checkpoint records
    of the run it belongs to."""
    return hashlib.sha256(json.dumps(as_json(settings), sort_keys=True).encode()).hexdigest()


def read_settings(path: Path) -> dict | None:
    """The stored settings, None if there are none; RunError for a corrupt file."""
    if not path.exists():
        return None
    try:
        return read_json(path)
    except RecordError as error:
        raise RunError(f"{error}; {AFRESH}") from None


def write_settings(path: Path, settings: dict) -> None:
    save_json(path, as_json(settings))


def load_or_fail(path: Path, what: str, loader: Callable[[], T]) -> T:
    """`loader()`, or RunError naming `path` if it fails (a corrupt or truncated file)."""
    try:
        return loader()
    except (KeyboardInterrupt, SystemExit, MemoryError, RunError):
        raise
    except Exception as error:  # noqa: BLE001 - any failure to read means a damaged file
        reason = " ".join((str(error) or type(error).__name__).split())
        raise RunError(f"cannot read the {what} {path} ({reason[:200]}); {AFRESH}") from None


def _holder(path: Path) -> str:
    try:
        pid = path.read_text().strip()
    except OSError:
        pid = ""
    return f"pid {pid}" if pid.isdigit() else "another process"


@contextmanager
def writer_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive, non-blocking flock on `path` for the block; RunInUse if another
    process holds it. The holder's pid is written into the file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunInUse(f"run folder {path.parent} is in use by {_holder(path)}") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)


class Records:
    """The JSON-lines records of one run; each checkpoint stores the file's size at its commit
    and the records that follow it, so a resume cuts the file back and re-appends them."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def size(self) -> int:
        return self.path.stat().st_size if self.path.exists() else 0

    def append(self, records: Sequence[dict]) -> None:
        append_jsonl(self.path, records)

    def restore(self, offset: int, records: Sequence[dict], digest: str | None = None) -> None:
        """Cut the file back to `offset` bytes and append `records` (a checkpoint's own). With
        `digest` (the sha256 the checkpoint recorded of those `offset` bytes), RunError
        before anything is cut unless the file still begins with them: a checkpoint of
        another run, or records edited since, are refused instead of spliced together."""
        if self.size() < offset:
            raise RunError(f"{self.path} is shorter than its checkpoint says "
                           f"({self.size()} < {offset} bytes); {AFRESH}")
        if digest is not None and self.prefix_digest(offset) != digest:
            raise RunError(f"{self.path} does not begin with the records its checkpoint "
                           f"committed (edited since, or the checkpoint is another run's); "
                           f"restore both from version control, or {AFRESH}")
        if self.path.exists():
            with self.path.open("r+b") as handle:
                handle.truncate(offset)
                handle.flush()
                os.fsync(handle.fileno())
        if records:
            self.append(records)
        if self.path.exists():
            self.read()  # a damaged record before the checkpoint's offset fails now

    def clear(self) -> None:
        self.restore(0, [])

    def write_all(self, records: Sequence[dict]) -> None:
        """Replace the file by `records`, atomically (a file written once, whole)."""
        with atomic_open(self.path, "w") as handle:
            handle.writelines(dumps(r) + "\n" for r in records)

    def digest(self) -> str:
        """The sha256 of the records file as it is now (of nothing when it is absent)."""
        data = self.path.read_bytes() if self.path.exists() else b""
        return hashlib.sha256(data).hexdigest()

    def prefix_digest(self, size: int) -> str:
        """The sha256 of the file's first `size` bytes."""
        data = self.path.read_bytes() if self.path.exists() else b""
        return hashlib.sha256(data[:size]).hexdigest()

    def verify_finished(self, offset: int, records: Sequence[dict], digest: str | None) -> None:
        """RunError unless the records of a finished run are those its last checkpoint
        committed: `offset` bytes whose sha256 is `digest` (when the checkpoint recorded one),
        then `records`. An emptied, cut or edited file is named, with what to do."""
        data = self.path.read_bytes() if self.path.exists() else b""
        if data:
            self.read()  # a damaged record anywhere is named as such
        # after the checkpoint's offset: exactly its records, nothing appended or inserted
        tail = "".join(dumps(jsonable(r)) + "\n" for r in records).encode()
        ok = (len(data) >= offset and data[offset:] == tail
              and (digest is None or hashlib.sha256(data[:offset]).hexdigest() == digest))
        if not ok:
            raise RunError(f"{self.path} is not what the finished run wrote (emptied, cut or "
                           f"edited since); restore it from version control, or {AFRESH}")

    def read(self) -> list[dict]:
        try:
            return read_jsonl(self.path)
        except RecordError as error:
            raise RunError(f"{error}; {AFRESH}") from None


def check_finite(what: str, values: dict[str, Any], step: int) -> None:
    """Diverged naming the fields of `values` that hold NaN or infinite numbers."""
    bad = non_finite_fields(jsonable(values))
    if bad:
        raise Diverged(f"training diverged by step {step}: non-finite {what} "
                       f"({', '.join(bad[:5])}); the run stops here, its last checkpoint is "
                       f"kept (change the hyper-parameters and use another output folder)")


def check_actions(actions: Any, step: int | None = None) -> Any:
    """`actions`, or Diverged if any is NaN or infinite (an environment's clipping would let
    NaN through)."""
    finite = np.isfinite(actions)
    if not np.all(finite):
        when = "" if step is None else f" by step {step}"
        raise Diverged(f"training diverged{when}: the policy returned "
                       f"{int(np.count_nonzero(~finite))} non-finite action values; the run "
                       f"stops here, its last checkpoint is kept (change the hyper-parameters)")
    return actions


def write_provenance(path: Path, clock: Clock, machine: dict[str, object],
                     **extra: object) -> None:
    """Time spent over every session and the machine of the latest one, beside the results
    (kept out of the records, which must match across reproductions)."""
    save_json(path, {"time": clock.totals(), "machine": machine, **extra})


class Run:
    """One session of a run, to be used while holding its writer lock: its files, records
    and clock (carried over from the checkpoint on resume)."""

    def __init__(self, files: RunFiles, settings: dict) -> None:
        self.files = files
        self.settings = as_json(settings)
        self.records = Records(files.records)
        self.clock = Clock()

    def start(self) -> None:
        """Begin a new run: write its settings, drop stale records."""
        self.files.root.mkdir(parents=True, exist_ok=True)
        write_settings(self.files.settings, self.settings)
        self.records.clear()

    def resume(self, carried_time: dict[str, float] | None, offset: int,
               records: Sequence[dict], digest: str | None = None) -> None:
        """Continue from a checkpoint: carry its time, cut the records back to it (checking
        the bytes before it against `digest`, where the checkpoint recorded one), and write
        the settings file if the run predates it."""
        self.clock = Clock(carried_time)
        self.records.restore(offset, records, digest)
        if not self.files.settings.exists():
            write_settings(self.files.settings, self.settings)

    def provenance(self, machine: dict[str, object], **extra: object) -> None:
        write_provenance(self.files.provenance, self.clock, machine, **extra)



class Trainer(Protocol):
    """What one learner family supplies to `drive`: its run's status, model, training,
    evaluations and summaries. `drive` holds the run's lock around every call but the
    first `status`."""

    lock: Path

    def status(self) -> Status:
        """'new', 'partial' or 'done'; RunError for a foreign or corrupt folder."""

    def committed_step(self) -> int:
        """The step of the committed checkpoint of a partial run, once its records are what
        that checkpoint says it wrote (RunError otherwise)."""

    def final_missing(self) -> bool:
        """Whether a finished run still lacks the final evaluation it asks for."""

    def done(self) -> dict:
        """The summary of a finished run, left as it is."""

    def open(self, status: Status) -> int:
        """Start a new run or resume a partial or finished one; the step it stands at."""

    def train(self, step: int, target: int) -> None:
        """Train from `step` to evaluation step `target`."""

    def commit(self, step: int) -> None:
        """Evaluate at `step`, then write its checkpoint and records."""

    def close(self) -> None:
        """Finish every commit in flight (also when training failed)."""

    def final(self) -> None:
        """The finished policy's final evaluation."""

    def stopped(self, step: int) -> dict:
        """What a run left partial at `step` returns."""

    def finish(self) -> dict:
        """The summary of the run that just finished."""


def drive(trainer: Trainer, eval_steps: Sequence[int], steps: int,
          stop_at: int | None = None) -> dict:
    """The run lifecycle of every learner: refuse a foreign folder before writing anything;
    take the writer lock and check the status again; leave a finished run (or one already
    at `stop_at`) untouched; otherwise start or resume it, evaluate and commit at step 0 and
    at every evaluation step up to `stop_at` (default `steps`), and once at `steps` run the
    final evaluation it asks for and return its summary."""
    if stop_at is not None and stop_at not in eval_steps:
        raise ValueError(f"stop_at {stop_at} is not an evaluation step")
    until = steps if stop_at is None else stop_at
    trainer.status()  # refuse before creating anything
    with writer_lock(trainer.lock):
        status = trainer.status()  # again, now that no one else can change it
        if status == "done" and not trainer.final_missing():
            return trainer.done()
        if status == "partial" and until < steps:
            at = trainer.committed_step()
            if at >= until:
                return trainer.stopped(at)
        step = trainer.open(status)
        try:
            if status == "new":
                trainer.commit(0)
            for target in eval_steps:
                if target <= step:
                    continue
                if target > until:
                    break
                trainer.train(step, target)
                step = target
                trainer.commit(target)
        finally:
            trainer.close()
        if step < steps:
            return trainer.stopped(step)
        if trainer.final_missing():
            trainer.final()
        return trainer.finish()
