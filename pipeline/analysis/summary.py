"""Collect every group of the experiment grid into results/<profile>/summary.json.

The groups, their labels and run folders come from experiments.toml
(pipeline.grid.experiments). Wall times, which differ from run to run, go to timing.json
beside the summary, so the summary of a profile is the same file whenever its runs give the
same records.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from infra.atomic import save_json
from infra.cli import InputError, OneLineParser, entry_point
from infra.jsonl import read_json
from infra.paths import results_dir
from pipeline.analysis.aggregate import GroupResults, MissingEvaluations, group_summary, load_group
from pipeline.grid.experiments import Grid, Group, budget, load_grid, replicate_name
from pipeline.grid.profiles import load_profile

LABELLING_FIELDS = ("rewards", "expert_wins", "correlation", "diagnostics", "n_episodes",
                    "n_experts", "n_transitions", "max_marginal_error", "constant")


def budget_problems(g: Group, loaded: GroupResults, profile: dict) -> list[str]:
    """What a group's records lack, or hold beyond, its budget: the runs (dataset replicate,
    training seed), the evaluation steps and the episodes per evaluation."""
    b = budget(profile, g.budget)
    replicates = b.datasets if g.learner_kind.reads_data else 1
    wanted = {(r, s) for r in range(replicates)
              for s in b.replicate_seeds(r if replicates > 1 else None)}
    found = set(loaded.runs)
    out = []
    if found != wanted:
        def runs(pairs: set) -> str:
            return ", ".join(f"seed {s}" if replicates == 1 else f"d{r} seed {s}"
                             for r, s in sorted(pairs)[:4]) + (" ..." if len(pairs) > 4 else "")
        if wanted - found:
            out.append(f"lacks {runs(wanted - found)}")
        if found - wanted:
            out.append(f"holds {runs(found - wanted)}, not in budget {b.name} (seeds "
                       f"{b.seeds})")
    steps = [0] if not g.learner_kind.trains or b.steps is None else list(
        dict.fromkeys([*range(0, b.steps + 1, int(b.eval_every or b.steps)), b.steps]))
    if list(loaded.steps) != steps:
        out.append(f"evaluated at steps {loaded.steps[0]:,}..{loaded.steps[-1]:,} "
                   f"({len(loaded.steps)}), budget {b.name}: 0..{steps[-1]:,} ({len(steps)})")
    if loaded.episodes != profile["eval_episodes"]:
        out.append(f"{loaded.episodes} episodes per evaluation, the profile "
                   f"{profile['eval_episodes']}")
    if loaded.final_episodes != (profile.get("final_episodes") or None):
        out.append(f"final evaluation of {loaded.final_episodes or 0} episodes per run, the "
                   f"profile {profile.get('final_episodes', 0)}")
    return out


def build_summary(profile: str, grid: Grid | None = None,
                  results: Path | None = None) -> tuple[dict, dict]:
    """(summary, timing) of every group found; groups without records are listed as missing,
    groups whose records do not match their budget (budget_problems) under `incomplete`
    (only when there are any) and are left out of `groups`."""
    budgets = load_profile(profile)
    grid = (grid or load_grid()).for_profile(budgets)
    res = results or results_dir(profile)
    groups, missing, timing, timed_steps = {}, [], {}, {}
    incomplete: dict[str, str] = {}
    for g in grid.groups:
        directory = res / g.run_dir
        if not directory.is_dir() or not any(directory.rglob("*.jsonl")):
            missing.append(g.name)
            continue
        try:
            loaded = load_group(g.name, directory, learner=g.learner)
        except MissingEvaluations as error:  # seeds at different steps, between sittings
            incomplete[g.name] = str(error).removeprefix(f"{g.name}: ")
            continue
        problems = budget_problems(g, loaded, budgets)
        if problems:
            incomplete[g.name] = "; ".join(problems)
            continue
        groups[g.name] = {"label": g.label, "dir": g.run_dir, "kind": g.kind,
                          "learner": g.learner, "dataset": g.dataset, "labeller": g.labeller,
                          "task": g.task, **group_summary(loaded)}
        timing[g.name] = {(f"d{rep}/{seed}" if loaded.replicates else str(seed)): wall
                          for (rep, seed), wall in sorted(loaded.wall_s.items())}
        timed_steps[g.name] = groups[g.name]["final_step"]
    labelling = {}
    for (dataset, labeller), n in grid.replicates(budgets).items():
        for r in range(n):
            name = replicate_name(dataset, r)
            path = res / "labels" / name / f"{labeller}.json"
            if path.exists():
                sidecar = read_json(path)
                labelling[f"{name}/{labeller}"] = {k: sidecar[k] for k in LABELLING_FIELDS
                                                   if k in sidecar}
    datasets, lengths = {}, {}
    for dataset, n in grid.dataset_replicates(budgets).items():
        for r in range(n):
            name, parts, sizes = replicate_name(dataset, r), {}, {}
            for part in ("experts", "unlabeled"):
                path = res / "datasets" / name / f"{part}.json"
                if path.exists():
                    sidecar = read_json(path)
                    parts[part], sizes[part] = sidecar["normalized_returns"], sidecar["lengths"]
            if parts:
                datasets[name], lengths[name] = parts, sizes
    summary = {"profile": profile, "groups": groups, "missing": missing,
               "labelling": labelling, "datasets": datasets, "dataset_lengths": lengths}
    if incomplete:
        summary["incomplete"] = incomplete
    return summary, {"profile": profile, "wall_s_per_seed": timing, "steps": timed_steps}


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.analysis.summary")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--out", type=Path, help="default: results/<profile>/summary.json")
    parser.add_argument("--partial", action="store_true",
                        help="write the summary even if some groups have no records or do "
                             "not match their budget (listed under 'missing' and "
                             "'incomplete', not summarised)")
    args = parser.parse_args(argv)
    load_profile(args.profile)  # ConfigError naming the known profiles
    if not results_dir(args.profile).is_dir():
        raise InputError(f"{results_dir(args.profile)} does not exist (run the pipeline first)")
    summary, timing = build_summary(args.profile)
    incomplete = summary.get("incomplete", {})
    if incomplete and not args.partial:
        name, why = next(iter(incomplete.items()))
        more = f" (and {len(incomplete) - 1} more groups)" if len(incomplete) > 1 else ""
        raise InputError(f"{results_dir(args.profile) / 'runs'}: group {name} {why}{more}; "
                         "finish its runs (make status) or pass --partial")
    if not summary["groups"]:
        raise InputError(f"no group of profile {args.profile!r} has results")
    if summary["missing"] and not args.partial:  # e.g. a group's run folder deleted
        missing = summary["missing"]
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise InputError(f"{results_dir(args.profile) / 'runs'}: group {missing[0]} has no "
                         f"records{more}; run it (make status) or pass --partial")
    out = args.out or results_dir(args.profile) / "summary.json"
    save_json(out, summary)
    save_json(out.with_name(out.name.replace("summary", "timing", 1) if "summary" in out.name
                            else f"{out.stem}.timing.json"), timing)
    for name, g in summary["groups"].items():
        f = g["final"]
        print(f"{name:12s} final {f['mean']:.3f} ± {f['std']:.3f} "
              f"(n={f['n']}, step {g['final_step']})")
    if summary["missing"]:
        print(f"missing groups: {', '.join(summary['missing'])}")
    for name, why in incomplete.items():
        print(f"incomplete, left out: {name}: {why}")
    return 0



if __name__ == "__main__":
    sys.exit(main())
