"""Command line: `python -m env collect | record | check`."""

from __future__ import annotations

from pathlib import Path

from env.task import TaskConfig
from infra.cli import OneLineParser, fail, non_negative_int, positive_int, run_cli, seed_int


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="python -m env", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    collect = sub.add_parser("collect", help="write expert demos and unlabeled trajectories")
    collect.add_argument("--out", required=True, type=Path, help="output directory")
    collect.add_argument("--seed", type=seed_int, default=0, help="dataset seed (0-999)")
    collect.add_argument("--experts", type=positive_int, default=10)
    collect.add_argument("--unlabeled", type=positive_int, default=100)
    collect.add_argument("--trajectory", choices=["square", "spline"], default="square")

    subset = sub.add_parser("subset", help="keep the highest-return episodes of a dataset")
    subset.add_argument("--data", required=True, type=Path, help="input .npz")
    subset.add_argument("--best", required=True, type=positive_int, help="episodes to keep")
    subset.add_argument("--out", required=True, type=Path, help="output .npz")

    record = sub.add_parser("record", help="log one episode of a policy to a rerun .rrd file")
    record.add_argument("--out", required=True, type=Path, help="output .rrd file")
    record.add_argument("--policy", choices=["expert", "zero", "random"], default="expert")
    record.add_argument("--episode-seed", type=non_negative_int,
                        help="an explicit episode seed (instead of the two options below)")
    record.add_argument("--run-seed", type=seed_int,
                        help="training-run seed whose evaluation episodes --eval-episode "
                             "indexes (default 0)")
    record.add_argument("--eval-episode", type=seed_int,
                        help="the J-th evaluation episode of --run-seed (default 0)")
    record.add_argument("--image-size", type=positive_int, default=128)
    record.add_argument("--trajectory", choices=["square", "spline"], default="square")
    return parser


def main(argv: list[str] | None = None) -> int:
    return run_cli(_main, argv)


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "subset":
        import numpy as np

        from env.collect import best_episodes
        from infra.atomic import save_npz

        if not args.data.is_file():
            fail(f"--data {args.data} does not exist")
        if args.out.suffix != ".npz":
            fail(f"--out must end in .npz, got {args.out}")
        with np.load(args.data) as data:
            flat = {k: data[k] for k in data.files}
        if "episode_ids" not in flat or "env_rewards" not in flat:
            fail(f"{args.data} lacks episode_ids or env_rewards")
        try:
            kept = best_episodes(flat, args.best)
        except ValueError as error:
            fail(str(error))
        save_npz(args.out, **kept)
        print(f"{args.out}: {args.best} episode(s), seeds {kept['episode_seeds'].tolist()}")
        return 0
    task = TaskConfig(trajectory=args.trajectory)
    if args.command == "collect":
        from env.collect import collect

        if args.out.exists() and not args.out.is_dir():
            fail(f"--out {args.out} exists and is not a directory")
        paths = collect(
            args.out, args.seed, args.experts, args.unlabeled, task, progress=print
        )
        for name, path in paths.items():
            print(f"{name}: {path}")
        return 0
    if args.command == "record":
        from env.record import record_episode, reference_policy
        from env.seeds import evaluation_seeds

        if args.out.suffix != ".rrd":
            fail(f"--out must end in .rrd, got {args.out}")
        if args.episode_seed is not None and (args.run_seed, args.eval_episode) != (None, None):
            fail("--episode-seed excludes --run-seed and --eval-episode")
        if args.episode_seed is None:
            run_seed, episode = args.run_seed or 0, args.eval_episode or 0
            args.episode_seed = int(evaluation_seeds(run_seed, episode + 1)[episode])
        summary = record_episode(
            reference_policy(args.policy, task, seed=args.episode_seed),
            args.episode_seed,
            args.out,
            task=task,
            image_size=args.image_size,
            name=args.policy,
        )
        print(f"{args.out}: {summary['length']} steps, return {summary['return']:.1f}")
        return 0
    return 2
