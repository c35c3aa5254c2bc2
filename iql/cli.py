"""Command line: `python -m iql train --dataset L.npz --seeds 0-9 --steps N --eval-every E
--out DIR` and `python -m iql record --run DIR --out-dir D`. Every argument is checked before
anything is written."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from infra.cli import InputError, OneLineParser, UsageError, run_cli
from infra.seeds import parse_seed_list
from iql.config import VARIANTS, IQLConfig


def parse_seeds(text: str) -> list[int]:
    """'0-9', '3', '0,2,5' or '0-4,7' -> sorted distinct seeds (env.seeds.parse_seed_list)."""
    try:
        return parse_seed_list(text)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def parse_steps_list(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise UsageError(f"bad step list {text!r} (use e.g. 10000,500000,1000000)") from None


def parse_dims(text: str) -> tuple[int, ...]:
    try:
        dims = tuple(int(s) for s in text.split(","))
    except ValueError:
        raise UsageError(f"bad hidden sizes {text!r} (use e.g. 256,256)") from None
    return dims


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m iql", description="Offline IQL on ActiveTrack data.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    d = IQLConfig()
    t = sub.add_parser("train", help="train N seeds in one vectorised program")
    t.add_argument("--dataset", required=True, help="offline .npz data set")
    t.add_argument("--seeds", required=True, help="e.g. 0-9")
    t.add_argument("--steps", required=True, type=int, help="gradient steps per seed")
    t.add_argument("--eval-every", required=True, type=int, help="steps between evaluations")
    t.add_argument("--out", required=True, help="run folder (resumed if it holds this run)")
    t.add_argument("--variant", choices=VARIANTS, default="iql")
    t.add_argument("--eval-episodes", type=int, default=d.eval_episodes)
    t.add_argument("--keep-paths-at", default=None,
                   help="evaluation steps whose cube/aim paths are kept (default: first, "
                        "middle and last evaluation)")
    t.add_argument("--keep-paths", type=int, default=d.keep_paths,
                   help="episodes per seed whose paths are kept")
    t.add_argument("--expectile", type=float, default=d.expectile)
    t.add_argument("--temperature", type=float, default=d.temperature)
    t.add_argument("--batch-size", type=int, default=d.batch_size)
    t.add_argument("--hidden", default=",".join(map(str, d.hidden_dims)))
    t.add_argument("--updates-per-call", type=int, default=d.updates_per_call,
                   help="gradient steps fused into one compiled call")
    t.add_argument("--fast-compile", action="store_true",
                   help="low XLA optimisation: quicker start, slower steps (smoke runs)")
    t.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    r = sub.add_parser("record", help="rerun recordings of a run's kept policies "
                                      "(first, middle and last evaluation by default)")
    r.add_argument("--run", required=True, help="a run folder written by `train`")
    r.add_argument("--out-dir", required=True, help="folder for step_<k>_seed<s>_ep<j>.rrd")
    r.add_argument("--seed", type=int, default=0, help="which of the run's seeds")
    r.add_argument("--episodes", type=int, default=3, help="evaluation episodes per step")
    r.add_argument("--image-size", type=int, default=128)
    return parser


def config_from_args(args: argparse.Namespace) -> IQLConfig:
    keep_at = parse_steps_list(args.keep_paths_at) if args.keep_paths_at else None
    if args.steps <= 0:
        raise UsageError(f"--steps must be > 0, got {args.steps}")
    if args.eval_every <= 0:
        raise UsageError(f"--eval-every must be > 0, got {args.eval_every}")
    try:
        return IQLConfig(
            hidden_dims=parse_dims(args.hidden), batch_size=args.batch_size,
            expectile=args.expectile, temperature=args.temperature, variant=args.variant,
            steps=args.steps, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
            keep_paths=args.keep_paths, keep_paths_at=keep_at,
            updates_per_call=args.updates_per_call, fast_compile=args.fast_compile)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def cmd_train(args: argparse.Namespace) -> int:
    from iql import data as data_mod
    from iql import train as train_mod

    seeds = parse_seeds(args.seeds)
    cfg = config_from_args(args)
    if args.eval_episodes > 1000:
        raise UsageError("--eval-episodes must be <= 1000")
    try:
        data = data_mod.load_dataset(args.dataset, cfg.variant, cfg.reward_scale)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    settings = train_mod.run_settings(cfg, seeds, data, args.dataset)
    try:
        status = train_mod.run_status(args.out, settings)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        backend = train_mod.env_backend()
    except ImportError as exc:
        raise UsageError(f"the evaluation package env.evaluation is unavailable: {exc}") from None
    if status == "done":
        print(f"run in {args.out} is already complete", file=sys.stderr)
    try:
        summary = train_mod.train(cfg, data, seeds, args.out, backend, dataset_path=args.dataset,
                                  progress=not args.no_progress)
    except train_mod.RunInUse as exc:
        raise UsageError(str(exc)) from None
    print(f"final mean normalised return over {len(seeds)} seeds at step "
          f"{summary['final_step']}: {summary['mean_final_normalized_return']:.4f}")
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    from pathlib import Path

    from iql import record

    if not (Path(args.run) / "settings.json").is_file():
        raise UsageError(f"--run {args.run} is not an IQL run folder (no settings.json)")
    if not 1 <= args.episodes <= 100:
        raise UsageError(f"--episodes must be in [1, 100], got {args.episodes}")
    if not 16 <= args.image_size <= 1024:
        raise UsageError(f"--image-size must be in [16, 1024], got {args.image_size}")
    try:
        record.record_run(args.run, args.out_dir, args.seed, args.episodes, args.image_size)
    except (ValueError, OSError) as exc:
        raise InputError(str(exc)) from None
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli(_main, argv)


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "train":
        return cmd_train(args)
    if args.command == "record":
        return cmd_record(args)
    raise UsageError(f"unknown command {args.command!r}")
