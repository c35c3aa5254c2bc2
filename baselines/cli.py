"""Command line: `python -m baselines train | reference | speed`.

train sac|ddpg --seeds 0-9 --steps 100000 --eval-every 10000 --out DIR [--workers N]
    [--<hyper-parameter> VALUE ...]   (every field of SACConfig / DDPGConfig)
reference zero random expert --seeds 0-9 --out DIR
replay sac|ddpg --seed 0 --steps 5000 --experts 10 --out DIR   (a replay dataset)
speed sac ddpg --steps 3000 [--library sb3|sbx] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from baselines.config import (
    HYPERPARAMETERS,
    LIBRARIES,
    METHODS,
    RunSettings,
    default_hyperparameters,
)
from baselines.reference import REFERENCE_POLICIES
from baselines.run_state import check_runs, verify_runs
from env.seeds import BLOCK
from infra.atomic import check_writable
from infra.cli import (
    InputError,
    OneLineParser,
    UsageError,
    add_dataclass_options,
    bounded_int,
    dataclass_from_args,
    entry_point,
    fail,
)
from infra.machine import usable_cores
from infra.seeds import MAX_SEED, parse_seed_list


def parse_seeds(text: str) -> tuple[int, ...]:
    """Seeds from '0-9', '3' or '0,2,5-7' (env.seeds.parse_seed_list), as an argparse type."""
    try:
        return tuple(parse_seed_list(text))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_task_args(parser: argparse.ArgumentParser, exclude: tuple[str, ...] = ()) -> None:
    parser.add_argument(
        "--seeds", type=parse_seeds, default=parse_seeds("0-9"), help="e.g. 0-9 or 0,3,5-7"
    )
    add_dataclass_options(parser.add_argument_group("run settings"), RunSettings, exclude=exclude)


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="python -m baselines", description="SAC / DDPG baselines")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    train = sub.add_parser("train", help="train SB3 SAC or DDPG, one process per seed")
    methods = train.add_subparsers(dest="method", required=True, parser_class=OneLineParser,
                                   metavar="{sac,ddpg}")
    for method in METHODS:
        one = methods.add_parser(method, help=f"train {method.upper()}")
        _add_task_args(one)
        one.add_argument("--workers", type=bounded_int(1, 64, "--workers"),
                         default=min(usable_cores(), 64),
                         help=f"seeds run at once, one process each (default: the usable "
                              f"cores, here {min(usable_cores(), 64)})")
        one.add_argument("--out", type=Path, required=True, help="output directory")
        one.add_argument("--stop-at", type=bounded_int(1, 10**9, "--stop-at"), default=None,
                         help="stop after the evaluation at this env step (an evaluation "
                              "step before --steps); the runs stay partial and resume there")
        one.add_argument("--check", action="store_true",
                         help="train nothing: check that --out holds these runs (their "
                              "settings, and records matching their checkpoints or summaries) "
                              "or nothing, and say where each stands")
        add_dataclass_options(one.add_argument_group(f"{method.upper()} hyper-parameters"),
                              HYPERPARAMETERS[method])

    reference = sub.add_parser("reference", help="evaluate the zero, random or expert policy")
    reference.add_argument("policies", nargs="+", choices=REFERENCE_POLICIES)
    _add_task_args(reference, exclude=("steps", "eval_every", "torch_threads"))
    reference.add_argument("--out", type=Path, required=True, help="output directory")

    replay = sub.add_parser("replay", help="write a replay dataset: expert demonstrations and "
                            "every episode an online learner completed while it trained")
    replay.add_argument("method", choices=METHODS)
    replay.add_argument("--seed", type=bounded_int(0, MAX_SEED, "--seed"), required=True,
                        help=f"dataset seed (also the learner's seed; 0-{MAX_SEED})")
    replay.add_argument("--steps", type=bounded_int(1, 10**7, "--steps"), required=True,
                        help="env steps the learner trains for")
    replay.add_argument("--experts", type=bounded_int(1, BLOCK, "--experts"), default=10,
                        help=f"expert demonstrations (1-{BLOCK})")
    add_dataclass_options(replay.add_argument_group("task"), RunSettings, exclude=(
        "steps", "eval_every", "eval_episodes", "torch_threads", "final_episodes"))
    replay.add_argument("--out", type=Path, required=True, help="output directory")

    speed = sub.add_parser("speed", help="measure training env steps per second")
    speed.add_argument("methods", nargs="*", choices=METHODS, help="default: sac ddpg")
    speed.add_argument("--steps", type=bounded_int(1, 10**7, "--steps"), default=3000,
                       help="steps after warm-up (default 3000; in [1, 1e+07])")
    speed.add_argument("--library", choices=LIBRARIES, default="sb3",
                       help="implementation timed (default sb3)")
    speed.add_argument("--out", type=Path, help="also write the measurements to this JSON file")
    return parser


def _check_out_dir(out: Path) -> None:
    if out.exists() and not out.is_dir():
        fail(f"--out {out} exists and is not a directory")


def _run_config(args: argparse.Namespace) -> RunSettings:
    return dataclass_from_args(RunSettings, args)


def _train(args: argparse.Namespace) -> int:
    _check_out_dir(args.out)
    run = _run_config(args)
    hp = dataclass_from_args(HYPERPARAMETERS[args.method], args)
    if args.stop_at is not None and args.stop_at not in run.eval_steps():
        raise UsageError(f"--stop-at {args.stop_at} is not an evaluation step of --steps "
                         f"{run.steps} --eval-every {run.eval_every}")
    if args.check:
        for seed, (state, step) in verify_runs(args.method, args.seeds, run, args.out,
                                               hp).items():
            print(f"{args.out} {args.method} seed {seed}: {state} at step {step} of {run.steps}")
        return 0
    status = check_runs(args.method, args.seeds, run, args.out, hp)
    from baselines.sb3_runs import WorkerFailed, train_seeds

    todo = [s for s, state in status.items() if state != "done"]
    at_once = min(args.workers, max(len(todo), 1))
    print(
        f"{args.method}: {len(args.seeds)} seeds, {len(todo)} to run, {at_once} at a time, "
        f"{run.steps} steps each",
        flush=True,
    )
    try:
        results = train_seeds(args.method, args.seeds, run, args.out, args.workers, hp,
                              stop_at=args.stop_at)
    except KeyboardInterrupt:
        print(f"error: interrupted; rerun the same command to resume {args.out}", file=sys.stderr)
        return 130
    failed = {s: r for s, r in results.items() if isinstance(r, Exception)}
    stopped = [r for r in results.values() if isinstance(r, dict) and "stopped_at" in r]
    done = [r for r in results.values() if not isinstance(r, Exception) and r not in stopped]
    if stopped:
        print(f"{args.method}: {len(stopped)} seeds stopped at step {args.stop_at} of "
              f"{run.steps} (resumable: run again without --stop-at, or with a later one)")
    if done:
        finals = np.array([r["final_normalized_mean"] for r in done])
        hours = sum(r["wall_s"] for r in done) / 3600
        print(
            f"{args.method}: final normalised return {finals.mean():.3f} ± {finals.std():.3f} "
            f"over {len(done)} seeds; {hours:.2f} h of wall-clock in total"
        )
    for seed, error in failed.items():
        if isinstance(error, WorkerFailed):
            continue  # the seed's process printed its own error line
        what = "" if isinstance(error, InputError | OSError) else f"{type(error).__name__}: "
        message = " ".join(str(error).split())
        print(f"error: {args.method} seed {seed}: {what}{message}", file=sys.stderr)
    return 1 if failed else 0


def _reference(args: argparse.Namespace) -> int:
    _check_out_dir(args.out)
    run = _run_config(args)
    from baselines.reference import write_reference

    for name in args.policies:
        scores = []
        for seed in args.seeds:
            record = write_reference(name, seed, args.out, run.eval_episodes, run.task(),
                                     run.final_episodes)
            scores.append(np.mean(record["normalized_returns"]))
        print(
            f"{name}: normalised return {np.mean(scores):.3f} ± {np.std(scores):.3f} over "
            f"{len(scores)} seeds x {run.eval_episodes} episodes -> {args.out / name}"
        )
    return 0


def _replay(args: argparse.Namespace) -> int:
    _check_out_dir(args.out)
    for name in ("experts.npz", "experts.json", "unlabeled.npz", "unlabeled.json"):
        check_writable(args.out / name, "--out")
    from baselines.replay import write_replay_dataset

    try:
        paths = write_replay_dataset(args.out, args.method, args.seed, args.steps,
                                     args.experts, _run_config(args).task())
    except ValueError as error:
        raise InputError(str(error)) from None
    for name, path in paths.items():
        print(f"{name}: {path}")
    return 0


def _speed(args: argparse.Namespace) -> int:
    if args.out is not None and args.out.is_dir():
        fail(f"--out {args.out} is a directory; give a .json file")
    from baselines.speed import measure_speed

    results = []
    for method in args.methods or METHODS:
        hp = replace(default_hyperparameters(method), library=args.library)
        result = measure_speed(method, args.steps, hp=hp)
        results.append(result)
        print(
            f"{method} ({args.library}): {result['env_steps_per_s']:.1f} env steps/s "
            f"({result['env_steps_per_cpu_s']:.1f} per CPU-second) over {args.steps} steps, "
            f"load average {result['loadavg_1min_before']:.2f}"
        )
    if args.out is not None:
        from infra.atomic import save_json

        save_json(args.out, results)
        print(f"wrote {args.out}")
    return 0


@entry_point
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    handlers = {"train": _train, "reference": _reference, "replay": _replay, "speed": _speed}
    return handlers[args.command](args)
