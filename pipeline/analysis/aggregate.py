"""Aggregate evaluation records (the shared JSON-lines schema) into curves and final scores.

A *group* is one method under one setting (e.g. OTR+IQL with 10 demos): every `*.jsonl`
file under its directory is read, and records are keyed by (dataset replicate, seed, step).
A group trained on several independently generated datasets keeps replicate r's runs in the
subfolder `d<r>/` of its directory (pipeline.grid.stages); any other folder (e.g. a seed chunk)
belongs to replicate 0, or to the `d<r>/` folder above it.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from infra.jsonl import read_jsonl
from infra.paths import FINAL_SUFFIX
from pipeline.analysis.stats import iqm, normalised_score, summarise


@dataclass
class GroupResults:
    """Evaluation results of one group: arrays over [run, evaluation step], one run per
    (dataset replicate, training seed), ordered by replicate then seed."""

    name: str
    seeds: list[int]  # training seed of each run
    steps: list[int]
    normalized: np.ndarray  # [runs, steps] mean normalised return over the episodes
    lengths: np.ndarray  # [runs, steps] mean episode length
    full_length: np.ndarray  # [runs, steps] fraction of episodes that ran to the limit
    episodes: int
    wall_s: dict[tuple[int, int], float]  # (replicate, seed) -> wall seconds
    replicates: list[int] | None = None  # dataset replicate of each run (None: all 0)
    # the one-off final evaluation of each run (None: the group has none): mean normalised
    # return and full-length fraction over its `final_episodes` episodes, at `final_at`
    final_eval: np.ndarray | None = None
    final_eval_full: np.ndarray | None = None
    final_episodes: int | None = None
    final_at: int | None = None

    @property
    def runs(self) -> list[tuple[int, int]]:
        return list(zip(self.replicate_list, self.seeds, strict=True))

    @property
    def replicate_list(self) -> list[int]:
        return self.replicates if self.replicates is not None else [0] * len(self.seeds)

    @property
    def final(self) -> np.ndarray:
        """Per-seed normalised return at the last evaluation."""
        return self.normalized[:, -1]


RECORD_FIELDS = ("seed", "step", "normalized_returns", "lengths")


class MissingEvaluations(ValueError):
    """Runs of a group recorded at different steps: the ordinary state of a profile run in
    sittings (the summary lists such a group as incomplete under --partial)."""
REPLICATE_FOLDER = re.compile(r"d(\d+)")


def replicate_of(path: Path, directory: Path) -> int:
    """The dataset replicate of a record file: the `d<r>` folder it lies in, else 0."""
    for part in path.relative_to(directory).parts[:-1]:
        match = REPLICATE_FOLDER.fullmatch(part)
        if match:
            return int(match.group(1))
    return 0


def _check_record(r: dict, where: str) -> None:
    missing = [k for k in RECORD_FIELDS if k not in r]
    if missing:
        raise ValueError(f"{where}: record lacks {missing}")
    for key in ("seed", "step"):  # 1.7 or true must not pass as 1
        if not isinstance(r[key], int) or isinstance(r[key], bool) or r[key] < 0:
            raise ValueError(f"{where}: {key} must be a non-negative integer, got {r[key]!r}")
    values, lengths = r["normalized_returns"], r["lengths"]
    if not isinstance(values, list) or not values or len(values) != len(lengths):
        raise ValueError(f"{where}: normalized_returns and lengths must be equal, non-empty lists")
    if any(not isinstance(v, int | float) or isinstance(v, bool) or not np.isfinite(v)
           for v in values):
        raise ValueError(f"{where}: normalized_returns holds a non-finite or non-numeric value")
    if any(not isinstance(n, int) or n < 0 for n in lengths):
        raise ValueError(f"{where}: lengths must be non-negative integers")


def checked_records(files: list[Path], directory: Path, name: str, learner: str | None
                    ) -> Iterator[tuple[int, str, dict]]:
    """(dataset replicate, file:line, record) of every record of `files`, each checked
    (`_check_record`) and, given `learner`, refused (ValueError naming the file) when its
    `method` names another policy (a run folder of another learner copied in)."""
    for path in files:
        replicate = replicate_of(path, directory)
        for number, r in enumerate(read_jsonl(path), 1):
            where = f"{path}:{number}"
            _check_record(r, where)
            if learner is not None and r.get("method") != learner:
                raise ValueError(f"{name}: {where} is a record of {r.get('method')!r}, not of "
                                 f"the group's learner {learner!r}; remove the stray file")
            yield replicate, where, r


def stray_record(cells: np.ndarray, runs: list[tuple[int, int]], steps: list[int],
                 origin: dict[tuple[int, int, int], str]) -> str | None:
    """A record that makes a run or an evaluation step of its own (a run recorded at under
    half the steps every other run has, or a step under half the runs record), named with its
    file and line; None when the gaps are ordinary missing evaluations."""
    present = ~np.isnan(cells)
    for i, run in enumerate(runs):
        if 0 < present[i].sum() < present.shape[1] / 2 and present.shape[0] > 1:
            j = int(np.nonzero(present[i])[0][0])
            return (f"a stray record: replicate {run[0]} seed {run[1]} step {steps[j]} at "
                    f"{origin[(*run, steps[j])]} (that seed has {int(present[i].sum())} of "
                    f"{present.shape[1]} evaluations); remove it or the file")
    for j, step in enumerate(steps):
        if 0 < present[:, j].sum() < present.shape[0] / 2 and present.shape[1] > 1:
            i = int(np.nonzero(present[:, j])[0][0])
            return (f"a stray record: replicate {runs[i][0]} seed {runs[i][1]} step {step} at "
                    f"{origin[(*runs[i], step)]} (only {int(present[:, j].sum())} of "
                    f"{present.shape[0]} runs evaluate at that step); remove it or the file")
    return None


def load_group(name: str, directory: str | Path, max_steps: int = 500,
               learner: str | None = None) -> GroupResults:
    """Read every record under `directory`. A missing (seed, step) cell, a record read twice
    (in one file or two), a malformed record or, given `learner`, a record whose `method`
    names another policy (a run folder of another learner copied in) is a ValueError naming
    the files."""
    directory = Path(directory)
    files = sorted(p for p in directory.rglob("*.jsonl") if not p.name.endswith(FINAL_SUFFIX))
    records: list[tuple[int, dict]] = []
    origin: dict[tuple[int, int, int], str] = {}
    for replicate, where, r in checked_records(files, directory, name, learner):
        key = (replicate, int(r["seed"]), int(r["step"]))
        if key in origin:
            raise ValueError(f"{name}: dataset replicate {key[0]} seed {key[1]} step "
                             f"{key[2]} recorded twice ({origin[key]} and {where}); remove "
                             "the stale file")
        origin[key] = where
        records.append((replicate, r))
    if not records:
        raise FileNotFoundError(f"no evaluation records under {directory}")
    runs = sorted({(rep, int(r["seed"])) for rep, r in records})
    steps = sorted({r["step"] for _, r in records})
    shape = (len(runs), len(steps))
    normalized, lengths, full = (np.full(shape, np.nan) for _ in range(3))
    wall: dict[tuple[int, int], float] = {}
    episodes = {len(r["lengths"]) for _, r in records}
    if len(episodes) != 1:
        raise ValueError(f"{name}: evaluations use different episode counts {sorted(episodes)}")
    for rep, r in records:
        run = (rep, int(r["seed"]))
        i, j = runs.index(run), steps.index(r["step"])
        normalized[i, j] = np.mean(r["normalized_returns"])
        lengths[i, j] = np.mean(r["lengths"])
        full[i, j] = np.mean(np.asarray(r["lengths"]) >= max_steps)
        for key in ("wall_s", "wall_time_s", "wall_seconds"):
            if key in r:
                wall[run] = max(wall.get(run, 0.0), float(r[key]))
    if np.isnan(normalized).any():
        stray = stray_record(normalized, runs, steps, origin)
        if stray:
            raise ValueError(f"{name}: {stray}")
        rows, cols = np.nonzero(np.isnan(normalized))
        missing = [(*runs[i], steps[j]) for i, j in zip(rows, cols, strict=True)]
        raise MissingEvaluations(f"{name}: missing evaluations (replicate, seed, step) "
                                 f"{missing[:5]}")
    replicates = [rep for rep, _ in runs]
    group = GroupResults(name, [seed for _, seed in runs], steps, normalized, lengths, full,
                         episodes.pop(), wall, replicates if any(replicates) else None)
    return with_final_evaluation(group, directory, max_steps, learner)


def with_final_evaluation(group: GroupResults, directory: Path, max_steps: int,
                          learner: str | None) -> GroupResults:
    """`group` with the final evaluation of its runs read from the `*.final.jsonl` files
    under `directory` (unchanged when there are none). ValueError naming the file for a
    malformed record, one of another learner, a run evaluated twice, a run the group does
    not have, a final step other than its last evaluation, differing episode counts, or
    runs without one while others have it."""
    found: dict[tuple[int, int], tuple[str, dict]] = {}
    finals = sorted(directory.rglob(f"*{FINAL_SUFFIX}"))
    for replicate, where, r in checked_records(finals, directory, group.name, learner):
        key = (replicate, int(r["seed"]))
        if key in found:
            raise ValueError(f"{group.name}: replicate {key[0]} seed {key[1]} has two final "
                             f"evaluations ({found[key][0]} and {where})")
        if key not in group.runs:
            raise ValueError(f"{group.name}: {where} is the final evaluation of replicate "
                             f"{key[0]} seed {key[1]}, a run without periodic records")
        if int(r["step"]) != group.steps[-1]:
            raise ValueError(f"{group.name}: {where} evaluates step {r['step']}, the runs "
                             f"end at {group.steps[-1]}")
        found[key] = (where, r)
    if not found:
        return group
    lacking = [run for run in group.runs if run not in found]
    if lacking:
        raise ValueError(f"{group.name}: runs (replicate, seed) {lacking[:4]} have no final "
                         f"evaluation while others do")
    episodes = {len(found[run][1]["lengths"]) for run in group.runs}
    if len(episodes) != 1:
        raise ValueError(f"{group.name}: final evaluations use different episode counts "
                         f"{sorted(episodes)}")
    rows = [found[run][1] for run in group.runs]
    group.final_eval = np.array([np.mean(r["normalized_returns"]) for r in rows])
    group.final_eval_full = np.array([np.mean(np.asarray(r["lengths"]) >= max_steps)
                                      for r in rows])
    group.final_episodes, group.final_at = episodes.pop(), group.steps[-1]
    return group


def final_units(group: dict) -> tuple[np.ndarray, list[int], str]:
    """The independent units of a group summary's final score: each dataset replicate's mean
    over its training seeds when the group has several replicates (so an interval carries
    dataset variance), else each training seed's final score. Returns (values, unit ids, what
    the units are)."""
    if "replicates" in group:
        reps = sorted(set(group["replicates"]))
        return (np.asarray(group["final_per_dataset"], dtype=np.float64), reps,
                "dataset seeds")
    return (np.asarray(group["final_per_seed"], dtype=np.float64), list(group["seeds"]),
            "training seeds")


def reference_group(groups: dict, learner: str, task: str | None) -> dict | None:
    """The reference group of `learner` (zero, expert) on `task`: the group of that learner
    whose summary names the task, or, for task None, the group named after the learner."""
    if task is None:
        return groups.get(learner)
    for g in groups.values():
        if g.get("learner") == learner and g.get("task") == task:
            return g
    return None


@cache
def score_anchors() -> tuple[str | None, str | None]:
    """The grid's score anchors (pipeline.grid.experiments.Grid.score_anchors)."""
    from pipeline.grid.experiments import load_grid

    return load_grid().score_anchors()


def group_score(groups: dict, value: float, difference: bool = False,
                task: str | None = None,
                anchors: tuple[str | None, str | None] | None = None) -> float | None:
    """The D4RL-style normalised score (0 = the group of the floor reference policy, the zero
    action; 100 = the ceiling's, the expert; both on `task`, whose reward the value must be
    on) of a return, or of a difference of returns; None without both reference groups.
    `anchors`: the (floor, ceiling) learners, by default the grid's."""
    floor, ceiling = anchors or score_anchors()
    if floor is None or ceiling is None:
        return None
    zero_g, expert_g = (reference_group(groups, name, task) for name in (floor, ceiling))
    if zero_g is None or expert_g is None:
        return None
    zero, expert = zero_g["final"]["mean"], expert_g["final"]["mean"]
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
    """Final-score statistics, the learning curve and provenance of one group. A group with
    several dataset replicates also lists each run's replicate and each replicate's mean."""
    extra, final = {}, group.final
    if group.replicates is not None:  # the final score's units are the datasets
        reps = np.asarray(group.replicates)
        final = np.array([group.final[reps == r].mean() for r in sorted(set(group.replicates))])
        extra = {"replicates": group.replicates, "final_per_dataset": final.tolist()}
    return {
        **extra,
        "seeds": group.seeds,
        "episodes_per_evaluation": group.episodes,
        "final_step": group.steps[-1],
        "final_per_seed": group.final.tolist(),
        "final": summarise(final),  # over dataset replicates where there are several
        "final_full_length": float(group.full_length[:, -1].mean()),
        "final_full_length_per_seed": group.full_length[:, -1].tolist(),
        "curve_per_seed": group.normalized.tolist(),
        "final_length_mean": float(group.lengths[:, -1].mean()),
        "curve": curve_summary(group),
        **({} if group.final_eval is None else {"final_eval": {
            "episodes": group.final_episodes, "step": group.final_at,
            "per_seed": group.final_eval.tolist(),
            "full_length_per_seed": group.final_eval_full.tolist()}}),
    }
