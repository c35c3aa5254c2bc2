"""Command line: `python -m env collect | subset | relabel | record | trivial`.

Every argument and output path is checked before any work: counts and seeds are bounded,
and an output that could not be written (a read-only folder, a file where a folder is
expected) stops the command with one line and exit status 1, leaving nothing behind.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from env.behaviour import MIXTURES
from env.seeds import BLOCK
from env.task import TASK_OPTIONS, TaskConfig
from infra.atomic import check_writable
from infra.cli import (
    OneLineParser,
    bounded_float,
    bounded_int,
    entry_point,
    fail,
    positive_int,
    seed_int,
    usage,
)

MAX_EPISODE_SEED = 2**31 - 1  # the largest seed a gymnasium episode is given
episode_count = bounded_int(1, BLOCK, "episode count")


def add_task_options(parser: argparse.ArgumentParser) -> None:
    """One option per task option (env.task.TASK_OPTIONS), today's task by default."""
    group = parser.add_argument_group("task options (env.task.TaskConfig)")
    for name, values in TASK_OPTIONS.items():
        group.add_argument(f"--{name}", choices=values, default=values[0],
                           help=f"default {values[0]}")


def task_of(args: argparse.Namespace) -> TaskConfig:
    """The TaskConfig the task options of `args` name."""
    return TaskConfig(**{name: getattr(args, name) for name in TASK_OPTIONS})


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="python -m env", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    collect = sub.add_parser("collect", help="write expert demos and unlabeled trajectories")
    collect.add_argument("--out", required=True, type=Path, help="output directory")
    collect.add_argument("--seed", type=seed_int, default=0, help="dataset seed (0-999)")
    collect.add_argument("--experts", type=episode_count, default=10,
                         help=f"expert demonstrations (1-{BLOCK})")
    collect.add_argument("--unlabeled", type=episode_count, default=100,
                         help=f"unlabeled trajectories (1-{BLOCK})")
    add_task_options(collect)
    collect.add_argument("--mixture", choices=sorted(MIXTURES), default="mixed-v1",
                         help="behaviour mixture of the unlabeled trajectories")

    subset = sub.add_parser("subset", help="keep the highest-return episodes of a dataset")
    subset.add_argument("--data", required=True, type=Path, help="input .npz")
    subset.add_argument("--best", required=True, type=positive_int, help="episodes to keep")
    subset.add_argument("--out", required=True, type=Path,
                        help="output .npz (and its .json sidecar); not the input")

    relabel = sub.add_parser("relabel", help="reward every step of a dataset with a constant "
                                             "(the survival-only control)")
    relabel.add_argument("--data", required=True, type=Path, help="input .npz")
    relabel.add_argument("--constant", required=True, type=bounded_float(-1e6, 1e6, "--constant"),
                         help="the reward of every step")
    relabel.add_argument("--out", required=True, type=Path,
                         help="output .npz (and its .json sidecar); not the input")

    record = sub.add_parser("record", help="log one episode of a policy to a rerun .rrd file")
    record.add_argument("--out", required=True, type=Path, help="output .rrd file")
    record.add_argument("--policy", choices=["expert", "zero", "random"], default="expert")
    record.add_argument("--episode-seed", type=bounded_int(0, MAX_EPISODE_SEED, "--episode-seed"),
                        help="an explicit episode seed (instead of the options below); the "
                             "random policy's generator is then seeded with it")
    record.add_argument("--run-seed", type=seed_int,
                        help="training-run seed whose evaluation episodes --eval-episode "
                             "indexes (default 0)")
    record.add_argument("--eval-episode", type=seed_int,
                        help="the J-th evaluation episode of --run-seed (default 0); the very "
                             "episode the evaluation ran, random actions included")
    record.add_argument("--eval-episodes", type=episode_count,
                        help="evaluation episodes per run, which the random policy's draws "
                             "depend on (default 10, as `baselines reference`)")
    record.add_argument("--image-size", type=bounded_int(16, 2048, "--image-size"), default=128)
    add_task_options(record)

    trivial = sub.add_parser("trivial", help="trivial-policy statistics of every task mode "
                                             "(env.modes) as JSON and a markdown table")
    trivial.add_argument("--out", required=True, type=Path, help="output directory")
    trivial.add_argument("--episodes", type=bounded_int(100, BLOCK, "--episodes"), default=100,
                         help=f"seeded episodes per policy and mode (100-{BLOCK})")
    return parser



@entry_point
def main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    commands = {"collect": _collect, "subset": _subset, "relabel": _relabel, "record": _record,
                "trivial": _trivial}
    return commands[args.command](args)


def _collect(args: argparse.Namespace) -> int:
    from env.collect import collect

    if args.out.exists() and not args.out.is_dir():
        fail(f"--out {args.out} exists and is not a directory")
    for name in ("experts.npz", "experts.json", "unlabeled.npz", "unlabeled.json"):
        check_writable(args.out / name, "--out")
    task = task_of(args)
    paths = collect(args.out, args.seed, args.experts, args.unlabeled, task, progress=print,
                    mixture=args.mixture)
    for name, path in paths.items():
        print(f"{name}: {path}")
    return 0


def _output_of(args: argparse.Namespace) -> None:
    """Check that --out is a writable .npz that is not --data or its sidecar."""
    from infra.fileset import check_output_file

    check_output_file(args.out, [args.data])


def _relabel(args: argparse.Namespace) -> int:
    from contract import dataset
    from contract.labels import constant_labels, label_diagnostics
    from infra.fileset import INPUTS_KEY, input_hashes, npz_writer, write_set

    _output_of(args)
    flat = dataset.load(args.data, require=("env_rewards",), unchecked=("rewards",),
                        name="--data")
    labelled = constant_labels(flat, args.constant)
    diagnostics = label_diagnostics(labelled["rewards"], flat["env_rewards"],
                                    flat["episode_ids"])
    sidecar = {
        "command": "relabel",
        "source": str(args.data),
        INPUTS_KEY: input_hashes([args.data]),
        "constant": args.constant,
        "n_episodes": len(dataset.episode_slices(flat["episode_ids"])),
        "n_transitions": int(len(flat["episode_ids"])),
        "rewards": {"min": args.constant, "max": args.constant, "mean": args.constant},
        "diagnostics": diagnostics,
    }
    write_set({args.out: (npz_writer(labelled), sidecar)})
    print(f"{args.out}: every step rewarded {args.constant:g}")
    return 0


def _subset(args: argparse.Namespace) -> int:
    import numpy as np

    from contract import dataset
    from env.collect import best_episodes, episode_summary
    from infra.fileset import INPUTS_KEY, input_hashes, npz_writer, write_set

    _output_of(args)
    flat = dataset.load(args.data, require=("env_rewards",), name="--data")
    try:
        kept = best_episodes(flat, args.best)
    except ValueError as error:
        fail(f"--data {args.data}: {error}")
    sidecar = {
        "command": "subset",
        "source": str(args.data),
        INPUTS_KEY: input_hashes([args.data]),
        "best": args.best,
        **episode_summary(kept),
    }
    if "episode_seeds" in kept:
        sidecar["episode_seeds"] = np.asarray(kept["episode_seeds"]).tolist()
    write_set({args.out: (npz_writer(kept), sidecar)})
    seeds = sidecar.get("episode_seeds", "unknown")
    print(f"{args.out}: {args.best} episode(s), seeds {seeds}")
    return 0


def _record(args: argparse.Namespace) -> int:
    from env.record import evaluated_episode_policy, record_episode, reference_policy
    from env.seeds import evaluation_seeds

    if args.out.suffix != ".rrd":
        usage(f"--out must end in .rrd, got {args.out}")
    evaluation = (args.run_seed, args.eval_episode, args.eval_episodes)
    if args.episode_seed is not None and evaluation != (None, None, None):
        usage("--episode-seed excludes --run-seed, --eval-episode and --eval-episodes")
    run_seed, episode = args.run_seed or 0, args.eval_episode or 0
    n_episodes = args.eval_episodes or 10
    if args.episode_seed is None and episode >= n_episodes:
        usage(f"--eval-episode {episode} is not one of the {n_episodes} evaluation episodes "
              "(--eval-episodes)")
    check_writable(args.out, "--out")
    task = task_of(args)
    if args.episode_seed is None:
        episode_seed = int(evaluation_seeds(run_seed, n_episodes)[episode])
        policy = evaluated_episode_policy(args.policy, task, run_seed, n_episodes, episode)
    else:
        episode_seed = args.episode_seed
        policy = reference_policy(args.policy, task, seed=episode_seed)
    summary = record_episode(policy, episode_seed, args.out, task=task,
                             image_size=args.image_size, name=args.policy)
    print(f"{args.out}: {summary['length']} steps, return {summary['return']:.3f}")
    return 0


def _trivial(args: argparse.Namespace) -> int:
    from env.modes import write_trivial_table

    if args.out.exists() and not args.out.is_dir():
        fail(f"--out {args.out} exists and is not a directory")
    for name in ("trivial.json", "trivial.md"):
        check_writable(args.out / name, "--out")
    for path in write_trivial_table(args.out, args.episodes):
        print(path)
    return 0
