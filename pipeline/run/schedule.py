"""The order make starts a profile's stages in: the inputs of the runs first (the replay
datasets, each of which trains an online learner, before the rest), then the runs, longest
first, so that under `make -j2` the long groups start at once and the short ones fill the
gaps at the end. Results do not depend on the order.

Standard library only: the Makefile runs pipeline.run.makefile with the system Python.
"""

from __future__ import annotations

from collections.abc import Sequence

from pipeline.grid.experiments import Grid, budget
from pipeline.grid.stage_spec import StageSpec
from pipeline.grid.stages import run_stages


def run_costs(grid: Grid, profile: dict, timing: dict | None = None) -> dict[str, float]:
    """Expected cost of each run stage (by stage key), for ordering them longest first.
    With a measured time for every run stage at its budget's steps (`timing`: a timing.json
    of this profile) it is seconds: offline seeds train vectorised in one process (its wall
    time), online and reference seeds one after another (their sum). Otherwise it is
    seed-steps (a reference run costs 0)."""
    grid = grid.for_profile(profile)
    walls = (timing or {}).get("wall_s_per_seed", {})
    timed_steps = (timing or {}).get("steps", {})
    measured: dict[str, float] = {}
    estimated: dict[str, float] = {}
    for g in grid.groups:
        b = budget(profile, g.budget)
        # times measured at another budget's steps say nothing about this one
        times = walls.get(g.name, {}) if b.steps in (None, timed_steps.get(g.name)) else {}
        for s in run_stages(grid, profile, g):
            estimated[s.key] = float(len(s.seeds) * (s.steps or 0))
            prefix = "" if s.replicate is None else f"d{s.replicate}/"
            wanted = [f"{prefix}{seed}" for seed in s.seeds]
            if all(k in times for k in wanted):
                values = [float(times[k]) for k in wanted]
                share = (s.steps or 0) / b.steps if b.steps else 1.0  # a stage's part of a run
                measured[s.key] = share * (max(values) if g.learner_kind.vectorised_seeds
                                           else sum(values))
    return measured if measured.keys() == estimated.keys() else estimated


def run_order(grid: Grid, profile: dict, all_stages: Sequence[StageSpec],
              timing: dict | None = None) -> tuple[list[StageSpec], list[str]]:
    """(the run stages, longest first; the files they train on that other stages make,
    replay datasets first)."""
    runs = [s for s in all_stages if s.kind == "run"]
    costs = run_costs(grid, profile, timing)
    runs.sort(key=lambda s: -costs[s.key])  # stable: ties keep the grid's order
    made = {t: s for s in all_stages if s.kind != "run" for t in s.targets}
    inputs = list(dict.fromkeys(f for s in runs for f in s.inputs if f in made))
    inputs.sort(key=lambda f: not (made[f].kind == "data" and made[f].entry == "baselines"))
    return runs, inputs
