"""Check the hyper-parameters experiments.toml sets per group against each learner's own
dataclass (its field names and bounds) before anything runs:
`python -m pipeline.grid.hyperparameters --profile P` (the first step of `make reproduce`).

An offline learner's package `<module>` lists its learners in `<module>.registry.LEARNERS`
(as iql.registry does), each with its hyper-parameter dataclass (`config`); an online
learner's is `baselines.config.HYPERPARAMETERS[<learner>]`.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence

from infra.cli import InputError, OneLineParser, entry_point
from pipeline.grid.experiments import Grid, GridError, Group, load_grid
from pipeline.grid.profiles import load_profile


def learner_config(grid: Grid, learner: str) -> type:
    """The hyper-parameter dataclass of a trained (offline or online) learner of the grid."""
    row = grid.learners[learner]
    kind = row.learner_kind
    if kind.config is None:
        raise GridError(f"learners.{learner}: a {kind.name} learner has no hyper-parameters")
    try:
        return kind.config(row, learner)
    except LookupError as error:
        raise GridError(f"learners.{learner}: {error}") from None


def check_group(grid: Grid, g: Group) -> None:
    """GridError naming the group unless its hyper-parameters build its learner's dataclass
    (known fields, values within their bounds)."""
    if not g.hyperparameters:
        return
    config = learner_config(grid, g.learner)
    known = {f.name for f in dataclasses.fields(config) if f.init}
    values = dict(g.hyperparameters)
    unknown = sorted(set(values) - known)
    if unknown:
        raise GridError(f"experiments.toml group {g.name}: {unknown[0]!r} is not a "
                        f"hyper-parameter of {g.learner} ({', '.join(sorted(known))})")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    try:
        config(**values)
    except (TypeError, ValueError) as error:
        raise GridError(f"experiments.toml group {g.name}: {error}") from None


def check_labellers(grid: Grid) -> int:
    """GridError naming the labeller unless `otr label`'s own parser takes its options and
    values (`--epsilon -5`, an option without its value); how many labellers set some."""
    from infra.cli import UsageError
    from otr.cli import build_parser

    used = {g.labeller for g in grid.groups if g.labeller is not None}
    named = [n for n in sorted(used) if grid.labellers[n].options]
    for name in named:
        options = list(grid.labellers[name].options)
        try:
            build_parser().parse_args(["label", "--experts", "e.npz", "--dataset", "d.npz",
                                       "--out", "o.npz", *options])
        except UsageError as error:
            raise GridError(f"experiments.toml labellers.{name}: {error}") from None
    return len(named)


def check_grid(grid: Grid) -> int:
    """Check every trained group's hyper-parameters and every used labeller's options; how
    many groups set hyper-parameters."""
    groups = [g for g in grid.groups if g.hyperparameters]
    for g in groups:
        check_group(grid, g)
    check_labellers(grid)
    return len(groups)


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.grid.hyperparameters")
    parser.add_argument("--profile", required=True)
    args = parser.parse_args(argv)
    try:
        grid = load_grid().for_profile(load_profile(args.profile))
        n = check_grid(grid)
    except KeyError as error:
        raise InputError(error.args[0]) from None
    print(f"hyper-parameters of {n} group(s) of profile {args.profile}: within their "
          "learners' bounds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
