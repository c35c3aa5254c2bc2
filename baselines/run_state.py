"""Where a run keeps its files and whether it is new, interrupted or finished (no SB3 needed).

OUT/<method>/seed<k>.jsonl                records, one per evaluation
OUT/<method>/seed<k>.summary.json         written when the run is finished
OUT/<method>/checkpoints/seed<k>/         last checkpoint; state.json commits it
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from baselines.config import Hyperparameters, RunConfig, default_hyperparameters, to_dict

STATE = "state.json"
Status = Literal["new", "resume", "finished"]


class SettingsMismatch(ValueError):
    """An existing run in the output directory was made with other settings."""


@dataclass(frozen=True)
class RunPaths:
    """Where one run writes its records, summary and checkpoints."""

    records: Path
    summary: Path
    checkpoints: Path

    @classmethod
    def of(cls, out: Path, method: str, seed: int) -> RunPaths:
        root = Path(out) / method
        return cls(
            records=root / f"seed{seed}.jsonl",
            summary=root / f"seed{seed}.summary.json",
            checkpoints=root / "checkpoints" / f"seed{seed}",
        )


def read_state(directory: Path) -> dict[str, Any] | None:
    """The committed state of the checkpoint in `directory`, or None if there is none."""
    path = Path(directory) / STATE
    if not path.exists():
        return None
    with path.open() as handle:
        return json.load(handle)


def run_settings(method: str, seed: int, hp: Hyperparameters, run: RunConfig) -> dict[str, Any]:
    """Everything that determines a run's results, as stored with its checkpoints."""
    settings = {
        "method": method,
        "seed": int(seed),
        "hyperparameters": to_dict(hp),
        "run": to_dict(run),
    }
    return json.loads(json.dumps(settings))


def run_status(paths: RunPaths, settings: dict[str, Any]) -> Status:
    """Whether a run must start, resume or is done; refuses output made with other settings."""
    if paths.summary.exists():
        with paths.summary.open() as handle:
            found, where = json.load(handle)["settings"], paths.summary
    else:
        state = read_state(paths.checkpoints)
        if state is None:
            if paths.records.exists():
                raise SettingsMismatch(
                    f"{paths.records} exists without a checkpoint; remove it or use another --out"
                )
            return "new"
        found, where = state["settings"], paths.checkpoints
    if found != settings:
        diff = ", ".join(_differences(found, settings))
        raise SettingsMismatch(f"{where} was made with other settings ({diff})")
    return "finished" if paths.summary.exists() else "resume"


def _differences(found: dict, wanted: dict, prefix: str = "") -> list[str]:
    out: list[str] = []
    for key in sorted(set(found) | set(wanted)):
        a, b = found.get(key), wanted.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: {a!r} != {b!r}")
    return out


def check_runs(
    method: str, seeds: Sequence[int], run: RunConfig, out: Path, hp: Hyperparameters | None = None
) -> dict[int, Status]:
    """Status of every seed's run; raises SettingsMismatch before anything is written."""
    hp = hp or default_hyperparameters(method)
    return {
        seed: run_status(RunPaths.of(out, method, seed), run_settings(method, seed, hp, run))
        for seed in seeds
    }
