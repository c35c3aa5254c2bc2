"""`python -m pipeline.analysis.comparison --profile P [--task authors]`: the comparison table
of one task (every group of the profile on it: mean ± std, IQM, the D4RL-style score on that
task's zero-action and expert groups, the full-length fraction and the paper's Table 2
number beside ours) as results/<profile>/tables/comparison_<task>.{md,tex}. Notebook 06
writes the same tables for profiles that run the notebooks; this is the stage for those that
do not."""

from __future__ import annotations

import sys

from infra.cli import InputError, OneLineParser, entry_point
from infra.paths import results_dir
from pipeline.analysis.summary_schema import read_summary
from pipeline.analysis.tables import COMPARISON_HEADER, comparison_rows
from pipeline.grid.experiments import load_grid
from pipeline.grid.profiles import load_profile
from pipeline.publish.report import save_table


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.analysis.comparison")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--task", default="authors", help="a task of experiments.toml "
                        "(default: authors, the scale of the paper's numbers)")
    args = parser.parse_args(argv)
    profile = load_profile(args.profile)
    grid = load_grid().for_profile(profile)
    if args.task not in grid.tasks:
        raise InputError(f"experiments.toml has no task {args.task!r}")
    path = results_dir(args.profile) / "summary.json"
    if not path.is_file():
        raise InputError(f"{path} does not exist (run make reproduce PROFILE={args.profile})")
    summary = read_summary(path)
    rows = comparison_rows(summary, grid, task=args.task)
    if not rows:
        raise InputError(f"{path}: no group of task {args.task!r}")
    save_table(COMPARISON_HEADER, rows, args.profile, f"comparison_{args.task}")
    print(f"wrote results/{args.profile}/tables/comparison_{args.task}.{{md,tex}} "
          f"({len(rows)} groups)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
