"""Command line: `python -m iql train --dataset L.npz [--learner iql --rewards labels]
--seeds 0-9 --steps N --eval-every E --out DIR` and `python -m iql record --run DIR --out-dir
D`. The options of `train` come from the fields of iql.config's dataclasses (run settings
and hyper-parameters); every argument is range-checked before anything is written."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence

from contract.dataset import REWARD_SOURCES
from env.task import TASK_OPTIONS
from infra.cli import (
    InputError,
    OneLineParser,
    UsageError,
    add_dataclass_options,
    bounded_int,
    dataclass_from_args,
    entry_point,
    seed_int,
)
from infra.machine import limit_xla_threads, usable_cores, vectorised_threads
from infra.seeds import parse_seed_list
from iql.config import MAX_STEPS, RunSettings
from iql.registry import LEARNERS, check_rewards, learner_spec


def parse_seeds(text: str) -> list[int]:
    """'0-9', '3', '0,2,5' or '0-4,7' -> sorted distinct seeds (env.seeds.parse_seed_list)."""
    try:
        return parse_seed_list(text)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m iql", description="Offline IQL on ActiveTrack data.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    t = sub.add_parser("train", help="train N seeds in one vectorised program")
    t.add_argument("--dataset", required=True, help="offline .npz data set")
    t.add_argument("--seeds", required=True, help="e.g. 0-9")
    t.add_argument("--out", required=True, help="run folder (resumed if it holds this run)")
    t.add_argument("--learner", choices=tuple(LEARNERS), default="iql",
                   help="the learner (a row of iql.registry.LEARNERS; default iql)")
    t.add_argument("--rewards", choices=tuple(REWARD_SOURCES), default=None,
                   help="what it trains on: labels (the labeller's, e.g. OTR), true (the "
                        "environment's reward) or none (default: the learner's first, "
                        "iql labels, bc none)")
    t.add_argument("--trajectory", choices=TASK_OPTIONS["trajectory"], default=None,
                   help="evaluation task when the data set's sidecar records none (default: "
                        "the data set's task, else square)")
    add_dataclass_options(t.add_argument_group("run settings"), RunSettings)
    seen: set[str] = set()
    for name, spec in LEARNERS.items():  # a field shared by learners is one option
        fields = {f.name for f in dataclasses.fields(spec.config)}
        if fields - seen:
            group = t.add_argument_group(f"{name} hyper-parameters"
                                         + (" (bc uses the actor's)" if name == "iql" else ""))
            add_dataclass_options(group, spec.config, exclude=tuple(seen))
        seen |= fields
    t.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    t.add_argument("--threads", type=bounded_int(0, 1, "--threads"), default=None,
                   help="XLA's CPU threads: 1 (single-threaded) or 0 (every core); not a "
                        "setting of the run, its numbers do not depend on it (default: the "
                        "layout measured for this machine in benchmarks/rates.json, else 0)")
    t.add_argument("--check", action="store_true",
                   help="train nothing: check that --out holds this run (its settings, and "
                        "records matching its checkpoint) or nothing, and say where it stands")
    t.add_argument("--stop-at", type=bounded_int(1, MAX_STEPS, "--stop-at"), default=None,
                   help="stop after the evaluation at this step (an evaluation step before "
                        "--steps); the run stays partial and resumes from there")
    r = sub.add_parser("record", help="rerun recordings of a run's kept policies "
                                      "(first, middle and last evaluation by default)")
    r.add_argument("--run", required=True, help="a run folder written by `train`")
    r.add_argument("--out-dir", required=True, help="folder for step_<k>_seed<s>_ep<j>.rrd")
    r.add_argument("--seed", type=seed_int, default=0, help="which of the run's seeds")
    r.add_argument("--episodes", type=bounded_int(1, 100, "--episodes"), default=3,
                   help="evaluation episodes per step (in [1, 100])")
    r.add_argument("--image-size", type=bounded_int(16, 1024, "--image-size"), default=128,
                   help="in [16, 1024]")
    return parser


def configs_from_args(args: argparse.Namespace) -> tuple[object, RunSettings]:
    """(hyper-parameters of the learner, run settings); UsageError if out of range."""
    hp_cls = learner_spec(args.learner).config
    own = {f.name for f in dataclasses.fields(hp_cls)}
    for spec in LEARNERS.values():  # refuse options of other learners that were changed
        defaults = spec.config()
        for f in dataclasses.fields(spec.config):
            if f.name not in own and getattr(args, f.name, None) != getattr(defaults, f.name):
                raise UsageError(f"--{f.name.replace('_', '-')} does not apply to --learner "
                                 f"{args.learner}")
    return dataclass_from_args(hp_cls, args), dataclass_from_args(RunSettings, args)


def cmd_train(args: argparse.Namespace) -> int:
    from iql import data as data_mod
    from iql import train as train_mod
    from iql.task import resolve_task

    threads = args.threads
    if threads is None:
        try:
            threads = vectorised_threads(usable_cores())
        except ValueError as exc:
            raise InputError(str(exc)) from None
    limit_xla_threads(threads)
    seeds = parse_seeds(args.seeds)
    rewards = args.rewards or learner_spec(args.learner).rewards[0]
    try:
        check_rewards(args.learner, rewards)
    except ValueError as exc:
        raise UsageError(f"--rewards: {exc}") from None
    hp, run = configs_from_args(args)
    if args.stop_at is not None and args.stop_at not in run.eval_steps():
        raise UsageError(f"--stop-at {args.stop_at} is not an evaluation step of --steps "
                         f"{run.steps} --eval-every {run.eval_every}")
    scale = getattr(hp, "reward_scale", None)  # a learner without one: rewards as they are
    try:
        data = data_mod.load_dataset(args.dataset, rewards, scale)
        task, _ = resolve_task(args.dataset, args.trajectory)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    from env.task import ACT_DIM

    if (data.obs_dim, data.act_dim) != (task.obs_dim, ACT_DIM):
        raise InputError(f"{args.dataset}: observations of {data.obs_dim} and actions of "
                         f"{data.act_dim} dimensions, but its task evaluates with "
                         f"{task.obs_dim} and {ACT_DIM} (a dataset of another task?); nothing "
                         "was written")
    settings = train_mod.run_settings(args.learner, rewards, hp, run, seeds, data, args.dataset,
                                      task)
    if args.check:
        try:
            status, step = train_mod.verify_run(args.out, settings)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        print(f"{args.out}: {status} at step {step} of {run.steps}")
        return 0
    status = train_mod.run_status(args.out, settings)
    try:
        backend = train_mod.env_backend()
    except ImportError as exc:
        raise UsageError(f"the evaluation package env.evaluation is unavailable: {exc}") from None
    if status == "done":
        print(f"run in {args.out} is already complete", file=sys.stderr)
    summary = train_mod.train(args.learner, rewards, hp, run, data, seeds, args.out, backend,
                              task=task,
                              dataset_path=args.dataset, progress=not args.no_progress,
                              settings=settings, stop_at=args.stop_at)
    where = ("final" if summary["final_step"] >= run.steps
             else f"stopped at {summary['final_step']} of {run.steps} steps (resumable);")
    print(f"{where} mean normalised return over {len(seeds)} seeds at step "
          f"{summary['final_step']}: {summary['mean_final_normalized_return']:.4f}")
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    from pathlib import Path

    from iql import record

    if not (Path(args.run) / "settings.json").is_file():
        raise UsageError(f"--run {args.run} is not an IQL run folder (no settings.json)")
    try:
        record.record_run(args.run, args.out_dir, args.seed, args.episodes, args.image_size)
    except (ValueError, OSError) as exc:
        raise InputError(str(exc)) from None
    return 0


@entry_point
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "train":
        return cmd_train(args)
    if args.command == "record":
        return cmd_record(args)
    raise UsageError(f"unknown command {args.command!r}")
