"""What is done and what is left of a profile: `python -m pipeline.run.status --profile P`
(`make status PROFILE=P`).

Every run stage of the grid is read from the records on disk (not from make's stamps, which a
fresh clone lacks): done when every seed it trains has an evaluation at the step it trains
to and its own checkpoint (or finished summary) is there too, partial when one has gone
past the step it starts from, otherwise to run; a record past its run's checkpoint (a
stray or faked one) counts only as far as the checkpoint. The time left
of each stage comes from the rate its own group ran at (steps per second of wall-clock,
evaluations included, from the records' `wall_s`), or, for a group with no records yet, from
benchmarks/rates.json; stages whose estimate passes `--limit` minutes are flagged. A stage
whose run folder holds runs made with other run settings (steps, evaluation cadence or
episodes: the budget changed since) is `refused`, with no time left, since every start
refuses it; chunk folders that no stage trains (another `seeds_per_stage`) are listed.
"""

from __future__ import annotations

import math
import statistics
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from infra.cli import InputError, OneLineParser, bounded_int, entry_point
from infra.jsonl import RecordError, read_jsonl
from infra.machine import vectorised_threads
from infra.paths import FINAL_SUFFIX, ROOT
from pipeline.grid.experiments import Grid, budget, load_grid
from pipeline.grid.kinds import LearnerKind, threads
from pipeline.grid.profiles import load_profile
from pipeline.grid.stage_spec import StageSpec
from pipeline.grid.stages import stages
from pipeline.run.estimate import Rates, load_rates

DONE, PARTIAL, TO_RUN, REFUSED = "done", "partial", "to run", "refused"
SITTING_MINUTES = 45  # the longest a stage should take (docs/pipeline.md, "sittings")


@dataclass(frozen=True)
class StageState:
    """Where one run stage stands."""

    stage: StageSpec
    start: int  # the step it trains from
    end: int  # the step it trains to (0 for a reference policy)
    reached: int  # the lowest step every one of its seeds has reached (-1: no records)
    state: str
    seconds_left: float | None  # None: no rate to estimate it from
    why: str = ""  # a refused stage: the recorded settings its budget no longer matches


def reached_steps(run_dir: Path, seeds: Sequence[int]) -> tuple[dict[int, int], list[float]]:
    """(the last evaluated step of each of `seeds` in the records at or below `run_dir`,
    the wall-clock seconds per step of each record file's run). InputError naming a
    damaged record file."""
    last: dict[int, int] = {}
    rates: list[float] = []
    if not run_dir.is_dir():
        return last, rates
    for path in sorted(run_dir.rglob("*.jsonl")):
        if path.name.endswith(FINAL_SUFFIX):
            continue
        try:
            records = read_jsonl(path)
        except RecordError as error:
            raise InputError(str(error)) from None
        ends: dict[int, dict] = {}
        for number, r in enumerate(records, 1):
            seed, step = r.get("seed", -1), r.get("step", -1)
            if not all(isinstance(v, int) and not isinstance(v, bool) for v in (seed, step)):
                raise InputError(f"{path}:{number}: seed and step must be integers, got "
                                 f"{seed!r} and {step!r}")
            if seed in seeds and step > ends.get(seed, {}).get("step", -1):
                ends[seed] = r
        for seed, r in ends.items():
            last[seed] = max(last.get(seed, -1), int(r["step"]))
            wall = r.get("wall_s")
            if isinstance(wall, int | float) and wall > 0 and r["step"] > 0:
                rates.append(float(wall) / float(r["step"]))
    return last, rates


IQL_CHECKPOINT, IQL_META = "checkpoint.npz", "__meta__"  # iql.train, iql.checkpoint


def checkpoint_steps(run_dir: Path, seeds: Sequence[int], kind: LearnerKind) -> dict[int, int]:
    """The step each seed's own checkpoint (or finished summary) says it reached: what a
    record alone cannot claim. Vectorised seeds: OUT/checkpoint.npz's metadata (one for every
    seed of the folder); else seed<k>.summary.json (its `steps`) or
    checkpoints/seed<k>/state.json at or below `run_dir`. Seeds without one are left out;
    InputError for a damaged file."""
    import json

    import numpy as np

    out: dict[int, int] = {}
    try:
        if kind.vectorised_seeds:
            path = run_dir / IQL_CHECKPOINT
            if path.is_file():
                with np.load(path, allow_pickle=False) as f:
                    step = int(json.loads(f[IQL_META].tobytes().decode())["step"])
                out = dict.fromkeys(seeds, step)
            return out
        for seed in seeds:
            for path in run_dir.rglob(f"seed{seed}.summary.json"):
                out[seed] = int(json.loads(path.read_text())["steps"])
            if seed not in out:
                for path in run_dir.rglob(f"checkpoints/seed{seed}/state.json"):
                    out[seed] = int(json.loads(path.read_text())["step"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InputError(f"{run_dir}: a checkpoint or run summary cannot be read ({error})") \
            from None
    return out


def budget_mismatch(run_dir: Path, wanted: dict[str, int]) -> str:
    """How the run settings recorded at or below `run_dir` differ from `wanted` (run fields
    such as steps and eval_every; a field a run leaves out is at its default, 0), as
    "<file>: steps 250000 (now 300000)"; "" when they agree. Every start of such a run is
    refused, so the stage cannot run until its folder or the budget changes."""
    import json

    if not run_dir.is_dir():
        return ""
    for path in sorted(run_dir.rglob("*settings.json")):
        try:
            run = json.loads(path.read_text()).get("run", {})
        except (OSError, ValueError, AttributeError) as error:
            raise InputError(f"{path}: run settings cannot be read ({error})") from None
        differ = [f"{key} {run.get(key, 0)} (now {value})" for key, value in wanted.items()
                  if run.get(key, 0) != value]
        if differ:
            return f"{path}: {', '.join(differ)}"
    return ""


def left_over_chunks(stage_list: Sequence[StageSpec], root: Path) -> list[Path]:
    """Chunk folders (seeds-*) beside the profile's chunked run folders that no stage trains:
    runs of another `seeds_per_stage`, which no stage would ever resume or count."""
    wanted = {root / str(s.run_dir) for s in stage_list if s.chunk}
    parents = {path.parent for path in wanted}
    return sorted(child for parent in parents if parent.is_dir()
                  for child in parent.iterdir()
                  if child.is_dir() and child.name.startswith("seeds-") and child not in wanted)


def final_evaluated(run_dir: Path, seeds: Sequence[int]) -> bool:
    """Whether the final-evaluation records at or below `run_dir` cover all of `seeds`."""
    found: set[int] = set()
    for path in run_dir.rglob(f"*{FINAL_SUFFIX}"):
        try:
            found |= {int(r.get("seed", -1)) for r in read_jsonl(path)}
        except RecordError as error:
            raise InputError(str(error)) from None
    return set(seeds) <= found


def stage_states(grid: Grid, profile: dict, root: Path = ROOT) -> list[StageState]:
    """Every run stage of `profile` with its state and estimated time left."""
    run_list = [s for s in stages(grid, profile) if s.group is not None]
    per_group: dict[str, list[float]] = {}
    per_learner: dict[tuple[str, str], list[float]] = {}  # s per seed-step where vectorised
    seen: dict[str, tuple[dict[int, int], list[float]]] = {}
    for s in run_list:
        seen[s.key] = reached_steps(root / str(s.run_dir), s.seeds)
        per_group.setdefault(str(s.group), []).extend(seen[s.key][1])
        g = grid.group(str(s.group))
        share = len(s.seeds) if g.learner_kind.vectorised_seeds else 1
        per_learner.setdefault((g.learner, repr(g.hyperparameters)), []).extend(
            r / share for r in seen[s.key][1])
    fallback = load_rates().get("cpu")
    out = []
    previous_end: dict[tuple, int] = {}
    for s in run_list:
        g = grid.group(str(s.group))
        b = budget(profile, g.budget)
        unit = (s.group, s.replicate, s.seeds)
        start = previous_end.get(unit, 0)
        end = s.stop_at or b.steps or 0
        previous_end[unit] = end
        last, _ = seen[s.key]
        if g.learner_kind.trains:  # a record counts as far as the run's checkpoint agrees
            saved = checkpoint_steps(root / str(s.run_dir), s.seeds, g.learner_kind)
            last = {seed: min(step, saved.get(seed, -1)) for seed, step in last.items()}
        reached = min((last.get(seed, -1) for seed in s.seeds), default=-1)
        why = "" if not g.learner_kind.trains else budget_mismatch(root / str(s.run_dir), {
            "steps": int(b.steps or 0), "eval_every": int(b.eval_every or 0),
            "eval_episodes": int(profile["eval_episodes"]),
            "final_episodes": int(profile.get("final_episodes", 0))})
        if (reached >= end and s.stop_at is None and profile.get("final_episodes")
                and not final_evaluated(root / str(s.run_dir), s.seeds)):
            reached = end - 1  # trained, but its final evaluation is still to be written
        if why:
            state = REFUSED
        elif reached >= end:
            state = DONE
        elif reached > start:
            state = PARTIAL
        else:
            state = TO_RUN
        left = None
        if state in (DONE, REFUSED):
            left = 0.0
        else:
            seconds_per_step = _seconds_per_step(
                per_group.get(str(s.group), []), g.learner_kind, g.learner, len(s.seeds),
                fallback, dict(g.hyperparameters),
                per_learner.get((g.learner, repr(g.hyperparameters)), []))
            if seconds_per_step is not None:
                left = (end - max(reached, start)) * seconds_per_step
        out.append(StageState(s, start, end, reached, state, left, why))
    return out


def _seconds_per_step(measured: list[float], kind: LearnerKind, learner: str, seeds: int,
                      fallback: Rates | None,
                      hyperparameters: dict[str, object] | None = None,
                      alike: Sequence[float] = ()) -> float | None:
    """Seconds per step of one stage: its group's median measured rate; else the median
    of the profile's runs of the same learner with the same hyper-parameters (`alike`,
    seconds per seed-step where seeds are vectorised, so times `seeds`); else the
    benchmark's for its learner (seed-steps per second shared by vectorised seeds; env steps
    per second of one process); else None; 0 for a policy that does not train."""
    if not kind.trains:
        return 0.0
    if measured:
        return statistics.median(measured)
    if alike:
        return statistics.median(alike) * (seeds if kind.vectorised_seeds else 1)
    rate = None if fallback is None else fallback.steps_per_s(kind, learner, hyperparameters)
    if not rate:
        return None
    return seeds / rate if kind.vectorised_seeds else 1.0 / rate


def _minutes(seconds: float | None) -> str:
    return "?" if seconds is None else f"{seconds / 60:.0f} min"


def stage_threads(grid: Grid, jobs: int) -> Callable[[StageState], int]:
    """The threads of each stage of `grid` on `jobs` threads (pipeline.grid.kinds.threads, a
    vectorised program's from this machine's layout, infra.machine.vectorised_threads)."""
    vectorised = vectorised_threads(jobs)

    def of(state: StageState) -> int:
        group = state.stage.group
        kind = None if group is None else grid.group(group).learner_kind
        return threads(kind, len(state.stage.seeds), jobs, vectorised)

    return of


def report(states: Sequence[StageState], profile: str, limit: int, jobs: int,
           left_over: Sequence[Path] = (),
           threads_of: Callable[[StageState], int] = lambda _: 1) -> str:
    """The status table and its totals (refused stages and left-over chunk folders last);
    the wall-clock total counts each stage's threads (`threads_of`) out of `jobs`."""
    counts = {k: sum(1 for s in states if s.state == k)
              for k in (DONE, PARTIAL, TO_RUN, REFUSED)}
    lines = [f"profile {profile}: {len(states)} run stages: {counts[DONE]} done, "
             f"{counts[PARTIAL]} partial, {counts[TO_RUN]} to run"
             + (f", {counts[REFUSED]} refused" if counts[REFUSED] else ""), ""]
    width = max((len(s.stage.key) for s in states), default=10)
    for s in states:
        where = "" if s.end == 0 else f" {max(s.reached, s.start, 0):,}/{s.end:,}"
        flag = (" (over the limit)" if s.seconds_left is not None and s.state != DONE
                and s.seconds_left > 60 * limit else "")
        left = "" if s.state in (DONE, REFUSED) else _minutes(s.seconds_left)
        lines.append(f"{s.stage.key:{width}s}  {s.state + where:22s} {left}{flag}")
    todo = [s for s in states if s.state not in (DONE, REFUSED)]
    unknown = [s for s in todo if s.seconds_left is None]
    total = sum(s.seconds_left or 0.0 for s in todo)
    wall = sum((s.seconds_left or 0.0) * min(threads_of(s), jobs) for s in todo) / max(jobs, 1)
    over = [s for s in todo if s.seconds_left is not None and s.seconds_left > 60 * limit]
    lines.append("")
    lines.append(f"time left: {total / 60:.0f} min of stage time, about "
                 f"{math.ceil(wall / 60)} min on {jobs} threads ({wall / 3600:.1f} h; a "
                 "vectorised stage takes the threads of this machine's layout, every one "
                 "unless benchmarks/rates.json says one; an online stage one per seed)"
                 + (f" ({len(unknown)} stages without a rate to estimate from)"
                    if unknown else ""))
    lines.append(f"stages estimated over {limit} min: "
                 + (", ".join(s.stage.key for s in over) if over else "none"))
    refused = [s for s in states if s.state == REFUSED]
    if refused:
        lines.append("")
        lines.append("refused (their runs were made with settings the budget no longer has; "
                     "every start refuses them: restore the budget, or delete the run folder "
                     "to train afresh):")
        lines.extend(f"  {s.stage.key}: {s.why}" for s in refused)
    if left_over:
        lines.append("")
        lines.append("chunk folders no stage trains (another seeds_per_stage; move them "
                     "away or delete them):")
        lines.extend(f"  {path}" for path in left_over)
    return "\n".join(lines) + "\n"


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.run.status")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--limit", type=bounded_int(1, 10_000, "--limit"),
                        default=SITTING_MINUTES,
                        help=f"flag stages estimated longer (minutes; default {SITTING_MINUTES})")
    parser.add_argument("--jobs", type=bounded_int(1, 64, "--jobs"), default=2,
                        help="CPU threads, for the wall-clock estimate (default 2)")
    parser.add_argument("--next", type=bounded_int(1, 10_000, "--next"), default=None,
                        metavar="N", help="print only the make targets of the next N stages "
                                          "that can start (for make -j2 $(...))")
    args = parser.parse_args(argv)
    try:
        profile = load_profile(args.profile)
        grid = load_grid()
        states = stage_states(grid, profile)
        left_over = left_over_chunks([s.stage for s in states], ROOT)
    except KeyError as error:
        raise InputError(error.args[0]) from None
    if args.next is not None:
        print(" ".join(s.stage.targets[0] for s in ready(states)[:args.next]))
        return 0
    print(report(states, args.profile, args.limit, args.jobs, left_over,
                 stage_threads(grid, args.jobs)), end="")
    return 0


def ready(states: Sequence[StageState]) -> list[StageState]:
    """The stages not done whose earlier stages of the same run are all done, longest
    estimate first (the order make -j2 should start them in)."""
    done_ends: dict[tuple, set[int]] = {}
    for s in states:
        if s.state == DONE:
            done_ends.setdefault((s.stage.group, s.stage.replicate, s.stage.seeds),
                                 set()).add(s.end)
    def after_done(s: StageState) -> bool:
        return s.start == 0 or s.start in done_ends.get(
            (s.stage.group, s.stage.replicate, s.stage.seeds), set())

    out = [s for s in states if s.state not in (DONE, REFUSED) and after_done(s)]
    return sorted(out, key=lambda s: -(s.seconds_left or 0.0))


if __name__ == "__main__":
    sys.exit(main())
