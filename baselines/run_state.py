"""Where a run keeps its files and whether it is new, partial or done (no SB3 needed).

OUT/<method>/seed<k>.jsonl                records, one per evaluation
OUT/<method>/seed<k>.settings.json        the run's settings (hyper-parameters and run)
OUT/<method>/seed<k>.provenance.json      time spent and machine, beside the records
OUT/<method>/seed<k>.summary.json         written when the run is done
OUT/<method>/seed<k>.final.jsonl          the finished policy's final evaluation (if asked)
OUT/<method>/checkpoints/seed<k>/         last checkpoint; state.json commits it
OUT/<method>/.seed<k>.lock                held by the process training seed k
OUT/<method>/.lock                        held by the command training the method
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from baselines.config import Hyperparameters, RunSettings, default_hyperparameters, to_dict
from env.task import TASK_OPTIONS
from infra.jsonl import RecordError, read_json
from infra.paths import FINAL_SUFFIX
from infra.run import AFRESH, Records, RunError, RunFiles, Status, check_settings, read_settings

STATE = "state.json"


class SettingsMismatch(RunError):
    """An existing run in the output directory was made with other settings."""


@dataclass(frozen=True)
class RunPaths:
    """Where one run writes its records, summary, settings, provenance and checkpoints."""

    records: Path
    summary: Path
    checkpoints: Path
    settings: Path
    provenance: Path
    lock: Path
    final: Path

    @classmethod
    def of(cls, out: Path, method: str, seed: int) -> RunPaths:
        root = Path(out) / method
        return cls(
            records=root / f"seed{seed}.jsonl",
            summary=root / f"seed{seed}.summary.json",
            checkpoints=root / "checkpoints" / f"seed{seed}",
            settings=root / f"seed{seed}.settings.json",
            provenance=root / f"seed{seed}.provenance.json",
            lock=root / f".seed{seed}.lock",
            final=root / f"seed{seed}{FINAL_SUFFIX}",
        )

    def files(self) -> RunFiles:
        """The infra.run view of these paths."""
        return RunFiles(self.records.parent, self.settings, self.records, self.provenance,
                        self.lock)


def method_lock(out: Path, method: str) -> Path:
    """The lock held by a command training `method` into `out`."""
    return Path(out) / method / ".lock"


def read_state(directory: Path) -> dict[str, Any] | None:
    """The committed state of the checkpoint in `directory`, or None if there is none;
    RunError naming the file if it is corrupt."""
    path = Path(directory) / STATE
    if not path.exists():
        return None
    try:
        state = read_json(path)
    except RecordError as error:
        raise RunError(f"{error}; {AFRESH}") from None
    for key in ("step", "settings", "records_offset", "record", "tag"):
        if key not in state:
            raise RunError(f"{path}: not a checkpoint state (no {key!r}); {AFRESH}")
    return state


def read_summary(path: Path) -> dict[str, Any]:
    """A finished run's summary; RunError naming the file if it is corrupt."""
    try:
        summary = read_json(path)
    except RecordError as error:
        raise RunError(f"{error}; {AFRESH}") from None
    if "settings" not in summary:
        raise RunError(f"{path}: not a run summary (no 'settings'); {AFRESH}")
    return summary


def run_settings(method: str, seed: int, hp: Hyperparameters, run: RunSettings) -> dict[str, Any]:
    """Everything that determines a run's results, as stored with its checkpoints."""
    # Task options at today's defaults are left out, so settings of runs stored before the
    # options existed still match.
    defaults = {name: values[0] for name, values in TASK_OPTIONS.items() if name != "trajectory"}
    run_dict = {k: v for k, v in to_dict(run).items() if defaults.get(k, object()) != v}
    settings = {
        "method": method,
        "seed": int(seed),
        "hyperparameters": to_dict(hp),
        "run": run_dict,
    }
    return json.loads(json.dumps(settings))


def _check(found: dict, wanted: dict, where: Path) -> None:
    try:
        check_settings(found, wanted, where)
    except RunError as error:
        raise SettingsMismatch(str(error)) from None


def run_status(paths: RunPaths, settings: dict[str, Any]) -> Status:
    """Whether a run is new, partial (resumable) or done; refuses output made with other
    settings and corrupt settings, state or summary files (one line naming the file)."""
    stored = read_settings(paths.settings)
    if stored is not None:
        _check(stored, settings, paths.settings)
    if paths.summary.exists():
        _check(read_summary(paths.summary)["settings"], settings, paths.summary)
        return "done"
    state = read_state(paths.checkpoints)
    if state is None:
        if paths.records.exists() and paths.records.stat().st_size > 0:
            raise SettingsMismatch(
                f"{paths.records} exists without a checkpoint; remove it or use another --out"
            )
        return "new"
    _check(state["settings"], settings, paths.checkpoints / STATE)
    return "partial"


def check_runs(method: str, seeds: Sequence[int], run: RunSettings, out: Path,
               hp: Hyperparameters | None = None) -> dict[int, Status]:
    """Status of every seed's run; raises RunError before anything is written."""
    hp = hp or default_hyperparameters(method)
    return {
        seed: run_status(RunPaths.of(out, method, seed), run_settings(method, seed, hp, run))
        for seed in seeds
    }


def finished_summary(paths: RunPaths) -> dict[str, Any]:
    """The summary of a finished run, once its records are what it wrote (the digest the
    summary keeps); RunError naming the records file otherwise."""
    summary = read_summary(paths.summary)
    digest = summary.get("records_sha256")
    if digest is not None and Records(paths.records).digest() != digest:
        raise RunError(f"{paths.records} is not what the finished run wrote (emptied, cut "
                       f"or edited since); restore it from version control, or delete "
                       f"{paths.summary} and the records to train it again")
    return summary


def verify_runs(method: str, seeds: Sequence[int], run: RunSettings, out: Path,
                hp: Hyperparameters | None = None) -> dict[int, tuple[Status, int]]:
    """(status, step) of every seed's run in `out` once its settings are these and its
    records are what it wrote (a finished run: the digest its summary keeps; a partial one:
    the record its checkpoint ends on); RunError naming the file otherwise. Writes nothing:
    what a committed run must pass before a later sitting resumes it."""
    hp = hp or default_hyperparameters(method)
    out_status = {}
    for seed in seeds:
        paths = RunPaths.of(out, method, seed)
        status = run_status(paths, run_settings(method, seed, hp, run))
        step = 0
        if status == "done":
            finished_summary(paths)
            step = int(run.steps)
        elif status == "partial":
            state = read_state(paths.checkpoints)
            Records(paths.records).verify_finished(int(state["records_offset"]),
                                                   [state["record"]],
                                                   state.get("records_sha256"))
            step = int(state["step"])
        out_status[seed] = (status, step)
    return out_status
