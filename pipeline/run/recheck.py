"""Regenerate a profile's deterministic stages for real and check them against the stored
summary: `python -m pipeline.run.recheck --profile standard`.

The datasets (`env collect`, `env subset`) and the OTR labels (`otr label`) are
deterministic, so rerunning their grid stages into a scratch folder (build/recheck/<profile>/)
and comparing the dataset returns and labelling statistics with results/stored/<profile>/
catches a real regression in env/ or otr/ in a few minutes, without training anything
(stages whose inputs are ready run side by side, one per usable core). Only
replicate 0 of each collected dataset is rerun (the other replicates run the same code with
other seeds), and replay datasets are left to the smoke profile's check (each trains SAC).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from collections.abc import Sequence

from infra.cli import InputError, OneLineParser, UsageError, bounded_int, entry_point
from infra.jsonl import read_json
from infra.machine import usable_cores
from infra.paths import ROOT, stored_dir
from pipeline.analysis.check import Comparison, load_tolerances
from pipeline.analysis.summary import build_summary
from pipeline.grid.experiments import Grid, load_grid
from pipeline.grid.profiles import load_profile
from pipeline.grid.stage_spec import StageSpec
from pipeline.grid.stages import DatasetStage, dataset_stages
from pipeline.run.stage import execute
from pipeline.run.stage_graph import GraphError, run_when_ready, stage_needs


def rechecked(grid: Grid, stage: DatasetStage, datasets: Sequence[str] | None = None,
              labellers: Sequence[str] | None = None) -> bool:
    """Whether a deterministic stage is rerun: replicate 0 of a collected (not replay) dataset
    (of `datasets` only, when given), and its labels (by `labellers` only, when given)."""
    if stage.replicate != 0 or not grid.datasets[stage.dataset].collected:
        return False
    if datasets is not None and stage.dataset not in datasets:
        return False
    return labellers is None or stage.labeller is None or stage.labeller in labellers


def scratch_stages(profile_name: str, scratch: str, datasets: Sequence[str] | None = None,
                   labellers: Sequence[str] | None = None) -> list[StageSpec]:
    """The deterministic stages (of `datasets` and `labellers` only, when given), in
    dependency order, writing under `scratch` instead of data/ and results/."""
    grid, profile = load_grid(), load_profile(profile_name)
    moves = {f"data/{profile_name}/": f"{scratch}/data/",
             f"results/{profile_name}/": f"{scratch}/results/"}
    return [stage.spec.relocated(moves) for stage in dataset_stages(grid, profile)
            if rechecked(grid, stage, datasets, labellers)]


def run_stage(spec: StageSpec) -> None:
    """Run one stage with its bookkeeping; InputError with the last line of a failure."""
    with tempfile.TemporaryFile("w+") as log:
        if execute(spec, stdout=log) != 0:
            log.seek(0)
            last = (log.read().strip().splitlines() or ["no message"])[-1]
            raise InputError(f"{spec.command[:60]} ... failed: {last}")


def run_all(todo: list[StageSpec], workers: int) -> None:
    """Run every stage once the stages it needs have finished, `workers` at a time."""
    by_key = {s.key: s for s in todo}
    try:
        run_when_ready(list(by_key), stage_needs(todo), workers,
                       lambda key: run_stage(by_key[key]))
    except GraphError as error:
        raise InputError(f"recheck: {error}") from None


def of_roles(grid: Grid, roles: Sequence[str]) -> tuple[list[str], list[str]]:
    """The datasets and the labellers of the groups that play `roles`."""
    groups = [grid.role(r) for r in roles]
    return (sorted({str(g.dataset) for g in groups if g.dataset is not None}),
            sorted({str(g.labeller) for g in groups if g.labeller is not None}))


def _names(text: str | None, known: dict, option: str) -> list[str] | None:
    """A comma-separated list of known names (None for None); UsageError otherwise."""
    if text is None:
        return None
    names = [n for n in text.split(",") if n]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise UsageError(f"{option}: unknown name {', '.join(unknown)}" if unknown
                         else f"{option} names nothing")
    return names


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.run.recheck")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--datasets", help="only these datasets (comma-separated) and their "
                                           "labels (default: every collected dataset)")
    parser.add_argument("--labellers", help="only the labels of these labellers "
                                            "(comma-separated; default: every labeller)")
    parser.add_argument("--roles", help="only the datasets and labellers of these roles' "
                                        "groups (comma-separated, experiments.toml [roles]; "
                                        "instead of --datasets and --labellers)")
    parser.add_argument("--jobs", type=bounded_int(1, 64, "--jobs"), default=usable_cores(),
                        help="stages run at once (default: the usable cores)")
    args = parser.parse_args(argv)
    load_profile(args.profile)  # ConfigError naming the known profiles
    stored = read_json(stored_dir(args.profile) / "summary.json")
    scratch = f"build/recheck/{args.profile}"
    grid = load_grid()
    datasets = _names(args.datasets, grid.datasets, "--datasets")
    labellers = _names(args.labellers, grid.labellers, "--labellers")
    if args.roles is not None:
        if datasets is not None or labellers is not None:
            raise UsageError("--roles replaces --datasets and --labellers")
        datasets, labellers = of_roles(grid, _names(args.roles, grid.roles, "--roles") or [])
    shutil.rmtree(ROOT / scratch, ignore_errors=True)
    todo = scratch_stages(args.profile, scratch, datasets, labellers)
    if not todo:
        raise InputError(f"profile {args.profile} has no deterministic stage to recheck there")
    run_all(todo, args.jobs)
    ours, _ = build_summary(args.profile, results=ROOT / scratch / "results")
    tolerances = load_tolerances()
    c = Comparison()
    for section, tol in (("datasets", tolerances["deterministic"]),
                         ("labelling", tolerances["otr"])):
        if not stored.get(section):
            c.failures.append(f"the stored summary has no {section}")
            continue
        kept = {k: v for k, v in stored[section].items() if k in ours[section]}
        if not kept:
            c.failures.append(f"nothing of {section} was regenerated")
            continue
        c.same_numbers(section, ours[section], kept, tol["rtol"], tol["atol"])
    if c.failures:
        print(f"recheck {args.profile}: {len(c.failures)} value(s) outside tolerance")
        for line in c.failures:
            print(f"  {line}")
        return 1
    print(f"recheck {args.profile}: regenerated datasets and OTR labels match the stored "
          f"summary ({c.compared} numbers)")
    return 0



if __name__ == "__main__":
    sys.exit(main())
