"""Wall-clock and CPU accounting of a run, and a description of the machine it ran on."""

from __future__ import annotations

import os
import platform
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

PHASES = ("train_s", "eval_s", "checkpoint_s")


class Clock:
    """Seconds spent on a run, carried over from earlier sessions of the same run.

    `wall_s` and `cpu_s` (this process's CPU time) count the whole session; the phases
    split wall time into training, evaluation and checkpoint writing.
    """

    def __init__(self, carried: dict[str, float] | None = None) -> None:
        carried = carried or {}
        self._base = {k: float(carried.get(k, 0.0)) for k in ("wall_s", "cpu_s", *PHASES)}
        self.sessions = int(carried.get("sessions", 0)) + 1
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
        return {**totals, "sessions": self.sessions}


def cpu_model() -> str:
    """The CPU's model name as the OS reports it."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, object]:
    """Device, CPU, core count and library versions, for the record of a run."""
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    return {
        "device": "cpu",
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": numpy.__version__,
    }
