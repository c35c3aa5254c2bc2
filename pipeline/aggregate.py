"""Aggregate evaluation records (the shared JSON-lines schema) into curves and final scores.

A *group* is one method under one setting (e.g. OTR+IQL with 10 demos): every `*.jsonl`
file under its directory is read, and records are keyed by (seed, step).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from infra.jsonl import read_jsonl
from pipeline.stats import iqm, normalised_score, summarise


@dataclass
class GroupResults:
    """Evaluation results of one group: arrays over [seed, evaluation step]."""

    name: str
    seeds: list[int]
    steps: list[int]
    normalized: np.ndarray  # [seeds, steps] mean normalised return over the episodes
    lengths: np.ndarray  # [seeds, steps] mean episode length
    full_length: np.ndarray  # [seeds, steps] fraction of episodes that ran to the limit
    episodes: int
    wall_s: dict[int, float]

    @property
    def final(self) -> np.ndarray:
        """Per-seed normalised return at the last evaluation."""
        return self.normalized[:, -1]


RECORD_FIELDS = ("seed", "step", "normalized_returns", "lengths")


def _check_record(r: dict, where: str) -> None:
    missing = [k for k in RECORD_FIELDS if k not in r]
    if missing:
        raise ValueError(f"{where}: record lacks {missing}")
    values, lengths = r["normalized_returns"], r["lengths"]
    if not isinstance(values, list) or not values or len(values) != len(lengths):
        raise ValueError(f"{where}: normalized_returns and lengths must be equal, non-empty lists")
    if any(not isinstance(v, int | float) or isinstance(v, bool) or not np.isfinite(v)
           for v in values):
        raise ValueError(f"{where}: normalized_returns holds a non-finite or non-numeric value")
    if any(not isinstance(n, int) or n < 0 for n in lengths):
        raise ValueError(f"{where}: lengths must be non-negative integers")


def load_group(name: str, directory: str | Path, max_steps: int = 500) -> GroupResults:
    """Read every record under `directory`. A missing (seed, step) cell, a record read twice
    (in one file or two) or a malformed record is a ValueError naming the files."""
    files = sorted(Path(directory).rglob("*.jsonl"))
    records: list[dict] = []
    origin: dict[tuple[int, int], str] = {}
    for path in files:
        for number, r in enumerate(read_jsonl(path), 1):
            where = f"{path}:{number}"
            _check_record(r, where)
            key = (int(r["seed"]), int(r["step"]))
            if key in origin:
                raise ValueError(f"{name}: seed {key[0]} step {key[1]} recorded twice "
                                 f"({origin[key]} and {where}); remove the stale file")
            origin[key] = where
            records.append(r)
    if not records:
        raise FileNotFoundError(f"no evaluation records under {directory}")
    seeds = sorted({r["seed"] for r in records})
    steps = sorted({r["step"] for r in records})
    shape = (len(seeds), len(steps))
    normalized, lengths, full = (np.full(shape, np.nan) for _ in range(3))
    wall: dict[int, float] = {}
    episodes = {len(r["lengths"]) for r in records}
    if len(episodes) != 1:
        raise ValueError(f"{name}: evaluations use different episode counts {sorted(episodes)}")
    for r in records:
        i, j = seeds.index(r["seed"]), steps.index(r["step"])
        normalized[i, j] = np.mean(r["normalized_returns"])
        lengths[i, j] = np.mean(r["lengths"])
        full[i, j] = np.mean(np.asarray(r["lengths"]) >= max_steps)
        for key in ("wall_s", "wall_time_s", "wall_seconds"):
            if key in r:
                wall[r["seed"]] = max(wall.get(r["seed"], 0.0), float(r[key]))
    if np.isnan(normalized).any():
        rows, cols = np.nonzero(np.isnan(normalized))
        missing = [(seeds[i], steps[j]) for i, j in zip(rows, cols, strict=True)]
        raise ValueError(f"{name}: missing evaluations (seed, step) {missing[:5]}")
    return GroupResults(name, seeds, steps, normalized, lengths, full, episodes.pop(), wall)


def group_score(groups: dict, value: float, difference: bool = False) -> float | None:
    """The D4RL-style normalised score (0 = the zero-action group, 100 = the expert group) of
    a return, or of a difference of returns; None without both reference groups."""
    if "zero" not in groups or "expert" not in groups:
        return None
    zero, expert = groups["zero"]["final"]["mean"], groups["expert"]["final"]["mean"]
    score = (normalised_score(value, 0.0, expert - zero) if difference
             else normalised_score(value, zero, expert))
    return None if np.isnan(score) else float(score)


def curve_summary(group: GroupResults) -> dict[str, list[float]]:
    """Mean ± std over seeds (as the paper plots) and the IQM, per evaluation step."""
    n = group.normalized
    return {
        "steps": group.steps,
        "mean": n.mean(0).tolist(),
        "std": n.std(0, ddof=1).tolist() if len(group.seeds) > 1 else [0.0] * len(group.steps),
        "iqm": iqm(n, axis=0).tolist(),
        "length_mean": group.lengths.mean(0).tolist(),
        "length_std": group.lengths.std(0, ddof=1).tolist()
        if len(group.seeds) > 1
        else [0.0] * len(group.steps),
    }


def group_summary(group: GroupResults) -> dict:
    """Final-score statistics, the learning curve and provenance of one group."""
    return {
        "seeds": group.seeds,
        "episodes_per_evaluation": group.episodes,
        "final_step": group.steps[-1],
        "final_per_seed": group.final.tolist(),
        "final": summarise(group.final),
        "final_full_length": float(group.full_length[:, -1].mean()),
        "final_full_length_per_seed": group.full_length[:, -1].tolist(),
        "curve_per_seed": group.normalized.tolist(),
        "final_length_mean": float(group.lengths[:, -1].mean()),
        "curve": curve_summary(group),
    }
