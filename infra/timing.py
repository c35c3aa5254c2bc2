"""Wall-clock and CPU accounting of a run, carried over its sessions."""

from __future__ import annotations

import datetime as dt
import time
from collections.abc import Iterator
from contextlib import contextmanager

PHASES = ("train_s", "eval_s", "checkpoint_s")


class Clock:
    """Seconds spent on a run, carried over from earlier sessions of the same run.

    `wall_s` and `cpu_s` (this process's CPU time) count the whole session; the phases
    split wall time into training, evaluation and checkpoint writing; `started_utc` lists
    the start time of every session.
    """

    def __init__(self, carried: dict[str, float] | None = None) -> None:
        carried = carried or {}
        self._base = {k: float(carried.get(k, 0.0)) for k in ("wall_s", "cpu_s", *PHASES)}
        self.sessions = int(carried.get("sessions", 0)) + 1
        # when each session began (UTC, ISO 8601): the record that a run started after a
        # given commit, carried over its sessions like the seconds
        self.started = [*carried.get("started_utc", []),
                        dt.datetime.now(dt.UTC).isoformat(timespec="seconds")]
        self._phases = dict.fromkeys(PHASES, 0.0)
        self._wall0 = time.perf_counter()
        self._cpu0 = time.process_time()

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        """Add the wall time of the block to phase `name` ("train_s", "eval_s", ...)."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self._phases[name] += time.perf_counter() - start

    def totals(self) -> dict[str, float]:
        """Seconds so far over every session, rounded to milliseconds."""
        now = {
            "wall_s": time.perf_counter() - self._wall0,
            "cpu_s": time.process_time() - self._cpu0,
            **self._phases,
        }
        totals = {k: round(self._base[k] + now[k], 3) for k in self._base}
        return {**totals, "sessions": self.sessions, "started_utc": list(self.started)}
