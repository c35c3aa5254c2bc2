"""Train SAC or DDPG (stable-baselines3) on ActiveTrack, one seed per process.

A run evaluates at step 0 and every `eval_every` env steps, appending one shared-schema
record per evaluation to OUT/<method>/seed<k>.jsonl, and checkpoints itself after each
evaluation under OUT/<method>/checkpoints/seed<k>/. Rerunning an interrupted run resumes
from its last checkpoint; a finished run (OUT/<method>/seed<k>.summary.json) is skipped.
"""

from __future__ import annotations

import json
import multiprocessing
import signal
import sys
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import DDPG, SAC
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from baselines import checkpoint
from baselines.config import Hyperparameters, RunConfig, default_hyperparameters
from baselines.config import sb3_machine_info as machine_info
from baselines.evaluation import evaluate, sb3_policy
from baselines.run_state import RunPaths, read_state, run_settings, run_status
from baselines.training_env import make_vec_env
from env.evaluation import eval_record
from infra.atomic import save_json
from infra.jsonl import append_jsonl, read_jsonl
from infra.timing import Clock

ALGORITHMS: dict[str, type[OffPolicyAlgorithm]] = {"sac": SAC, "ddpg": DDPG}
Progress = Callable[[str], None]


def report(line: str) -> None:
    """Default progress output: one flushed line on stdout (also from worker processes)."""
    print(line, flush=True)


def build_model(method: str, hp: Hyperparameters, run: RunConfig, seed: int) -> OffPolicyAlgorithm:
    """A fresh SB3 model on its own training env, seeded with the run seed, on the CPU.

    Also limits torch to `run.torch_threads` threads (process-wide).
    """
    torch.set_num_threads(run.torch_threads)
    return ALGORITHMS[method](
        "MlpPolicy",
        make_vec_env(run.task()),
        seed=seed,
        device="cpu",
        verbose=0,
        **hp.sb3_kwargs(run.steps),
    )


def _restore_records(path: Path, state: dict[str, Any]) -> None:
    """Cut the JSONL back to the checkpoint and (re)append the checkpoint's own record."""
    offset = int(state["records_offset"])
    size = path.stat().st_size if path.exists() else 0
    if size < offset:
        raise RuntimeError(f"{path} is shorter than its checkpoint records ({size} < {offset})")
    if path.exists():
        with path.open("r+b") as handle:
            handle.truncate(offset)
    append_jsonl(path, [state["record"]])


def _progress_line(record: dict, total: int) -> str:
    scores = np.asarray(record["normalized_returns"])
    return (
        f"{record['method']} seed {record['seed']} step {record['step']:>7}/{total}: "
        f"normalised return {scores.mean():.3f} (min {scores.min():.3f}, max {scores.max():.3f})"
        f", {len(scores)} episodes, {record['wall_s']:.0f} s"
    )


def train_run(
    method: str,
    seed: int,
    run: RunConfig,
    out: Path,
    hp: Hyperparameters | None = None,
    progress: Progress = report,
    on_checkpoint: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Train one seed to `run.steps` env steps (resuming if it can) and return its summary.

    `on_checkpoint(step)` is called after each committed checkpoint (tests use it to
    interrupt a run).
    """
    hp = hp or default_hyperparameters(method)
    paths = RunPaths.of(out, method, seed)
    settings = run_settings(method, seed, hp, run)
    status = run_status(paths, settings)
    if status == "finished":
        progress(f"{method} seed {seed}: finished, skipped ({paths.summary})")
        checkpoint.drop_training_state(paths.checkpoints)
        with paths.summary.open() as handle:
            return json.load(handle)

    torch.set_num_threads(run.torch_threads)
    task = run.task()
    if status == "resume":
        clock = Clock(read_state(paths.checkpoints)["time"])
        model, state = checkpoint.load(paths.checkpoints, ALGORITHMS[method])
        if model.num_timesteps != state["step"]:
            raise RuntimeError(f"checkpoint step {state['step']} != model {model.num_timesteps}")
        _restore_records(paths.records, state)
        progress(f"{method} seed {seed}: resumed at step {state['step']}")
    else:
        clock = Clock()
        model = build_model(method, hp, run, seed)

    def evaluate_and_commit(step: int) -> None:
        with clock.phase("eval_s"):
            result = evaluate(sb3_policy(model), seed, run.eval_episodes, task)
        spent = clock.totals()
        record = eval_record(
            method, seed, step, result.returns, result.lengths, max_steps=task.max_steps,
            wall_s=spent["wall_s"], cpu_s=spent["cpu_s"], device="cpu",
        )  # fmt: skip
        offset = paths.records.stat().st_size if paths.records.exists() else 0
        state = {"step": step, "settings": settings, "records_offset": offset, "record": record}
        with clock.phase("checkpoint_s"):
            checkpoint.save(paths.checkpoints, model, {**state, "time": clock.totals()})
        append_jsonl(paths.records, [record])
        progress(_progress_line(record, run.steps))
        if on_checkpoint is not None:
            on_checkpoint(step)

    if status == "new":
        evaluate_and_commit(0)
    for step in run.eval_steps():
        if step <= model.num_timesteps:
            continue
        with clock.phase("train_s"):
            model.learn(step - model.num_timesteps, reset_num_timesteps=False)
        if model.num_timesteps != step:
            raise RuntimeError(f"SB3 stopped at step {model.num_timesteps}, expected {step}")
        evaluate_and_commit(step)
    return _finish(paths, settings, run, clock, out)


def _finish(
    paths: RunPaths, settings: dict[str, Any], run: RunConfig, clock: Clock, out: Path
) -> dict[str, Any]:
    records = read_jsonl(paths.records)
    steps = [r["step"] for r in records]
    if steps != list(run.eval_steps()):
        raise RuntimeError(f"{paths.records} has evaluations at {steps}")
    spent = clock.totals()
    final = np.asarray(records[-1]["normalized_returns"])
    model = checkpoint.model_path(paths.checkpoints)
    summary = {
        "method": settings["method"],
        "seed": settings["seed"],
        "finished": True,
        "steps": run.steps,
        "evaluations": len(records),
        "final_normalized_mean": float(final.mean()),
        **spent,
        "train_env_steps_per_s": round(run.steps / max(spent["train_s"], 1e-9), 2),
        "machine": machine_info(),
        "model": str(model.relative_to(out)) if model is not None else None,
        "settings": settings,
    }
    save_json(paths.summary, summary)
    checkpoint.drop_training_state(paths.checkpoints)
    return summary


def _train_process(
    method: str, seed: int, run: RunConfig, out: Path, hp: Hyperparameters | None,
    progress: Progress,
) -> None:  # fmt: skip
    """Body of one seed's process: exit status 0 done, 1 failed, 130 interrupted."""
    try:
        train_run(method, seed, run, out, hp, progress)
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    except Exception as error:
        print(f"error: {method} seed {seed}: {type(error).__name__}: {error}", file=sys.stderr)
        raise SystemExit(1) from None


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def train_seeds(
    method: str,
    seeds: Sequence[int],
    run: RunConfig,
    out: Path,
    workers: int = 2,
    hp: Hyperparameters | None = None,
    progress: Progress = report,
) -> dict[int, dict[str, Any] | Exception]:
    """Train every seed, each in its own process, `workers` at a time (in-process if 1).

    Returns each seed's summary, or the exception that ended it. Interrupting the parent
    (SIGINT or SIGTERM) stops every running seed; each resumes from its last checkpoint
    when the command is run again. `progress` must be picklable when `workers > 1`.
    """
    results: dict[int, dict[str, Any] | Exception] = {}
    if workers <= 1 or len(seeds) <= 1:
        for seed in seeds:
            try:
                results[seed] = train_run(method, seed, run, out, hp, progress)
            except Exception as error:
                results[seed] = error
        return results

    context = multiprocessing.get_context("spawn")  # fresh interpreters: no inherited torch state
    pending, running = list(seeds), {}
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        while pending or running:
            while pending and len(running) < workers:
                seed = pending.pop(0)
                process = context.Process(
                    target=_train_process, args=(method, seed, run, out, hp, progress),
                    name=f"{method}-seed{seed}",
                )  # fmt: skip
                process.start()
                running[process.sentinel] = (seed, process)
            for sentinel in wait(list(running)):
                seed, process = running.pop(sentinel)
                process.join()
                if process.exitcode == 0:
                    with RunPaths.of(out, method, seed).summary.open() as handle:
                        results[seed] = json.load(handle)
                else:
                    results[seed] = RuntimeError(f"process exited with status {process.exitcode}")
    finally:
        for _, process in running.values():
            process.terminate()
            process.join()
        signal.signal(signal.SIGTERM, previous)
    return dict(sorted(results.items()))
