"""Train SAC or DDPG (stable-baselines3) on ActiveTrack, one seed per process.

A run evaluates at step 0 and every `eval_every` env steps, appending one shared-schema
record per evaluation to OUT/<method>/seed<k>.jsonl, and checkpoints itself after each
evaluation under OUT/<method>/checkpoints/seed<k>/. Rerunning an interrupted run resumes
from its last checkpoint; a finished run (OUT/<method>/seed<k>.summary.json) is skipped.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import DDPG, SAC
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from baselines import checkpoint
from baselines.config import Hyperparameters, RunSettings, default_hyperparameters
from baselines.config import sb3_machine_info as machine_info
from baselines.evaluation import evaluate, evaluate_final, sb3_policy
from baselines.run_state import (
    RunPaths,
    finished_summary,
    method_lock,
    read_state,
    read_summary,
    run_settings,
    run_status,
)
from baselines.training_env import make_vec_env
from env.evaluation import eval_record, write_final_record
from infra.atomic import save_json
from infra.fileset import file_sha256
from infra.run import (
    AFRESH,
    Records,
    Run,
    RunError,
    check_finite,
    writer_lock,
)
from infra.timing import Clock

ALGORITHMS: dict[str, type[OffPolicyAlgorithm]] = {"sac": SAC, "ddpg": DDPG}
Progress = Callable[[str], None]


def report(line: str) -> None:
    """Default progress output: one flushed line on stdout (also from worker processes)."""
    print(line, flush=True)


def build_model(method: str, hp: Hyperparameters, run: RunSettings, seed: int,
                env: VecEnv | None = None) -> OffPolicyAlgorithm:
    """A fresh SB3 model on its own training env (or `env`; standardised by a VecNormalize
    where `hp` asks for it), seeded with the run seed, on the CPU.

    Also limits torch to `run.torch_threads` threads (process-wide).
    """
    torch.set_num_threads(run.torch_threads)
    env = env if env is not None else make_vec_env(run.task())
    normalizer = hp.normalizer_kwargs()
    if normalizer is not None:
        env = VecNormalize(env, **normalizer)
    return silenced(ALGORITHMS[method](
        "MlpPolicy",
        env,
        seed=seed,
        device="cpu",
        verbose=0,
        **hp.sb3_kwargs(run.steps),
    ))


def silenced(model: OffPolicyAlgorithm) -> OffPolicyAlgorithm:
    """`model` with a logger that writes nothing: without one, every `learn` call makes an
    empty SB3-<time> folder in the temporary directory."""
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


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
    run: RunSettings,
    out: Path,
    hp: Hyperparameters | None = None,
    progress: Progress = report,
    on_checkpoint: Callable[[int], None] | None = None,
    stop_at: int | None = None,
) -> dict[str, Any]:
    """Train one seed to `run.steps` env steps (resuming if it can) and return its summary.

    With `stop_at` (an evaluation step) training stops after that evaluation's checkpoint
    and the run stays partial, to be resumed later; the return value is then
    `{"method", "seed", "stopped_at"}`. `on_checkpoint(step)` is called after each
    committed checkpoint (tests use it to interrupt a run).
    """
    if stop_at is not None and stop_at not in run.eval_steps():
        raise ValueError(f"stop_at {stop_at} is not an evaluation step")
    hp = hp or default_hyperparameters(method)
    paths = RunPaths.of(out, method, seed)
    settings = run_settings(method, seed, hp, run)
    run_status(paths, settings)  # refuse other settings before creating anything
    with writer_lock(paths.lock):
        return _train_locked(method, seed, run, out, hp, paths, settings, progress,
                             on_checkpoint, run.steps if stop_at is None else stop_at)


def _train_locked(
    method: str, seed: int, run: RunSettings, out: Path, hp: Hyperparameters, paths: RunPaths,
    settings: dict[str, Any], progress: Progress, on_checkpoint: Callable[[int], None] | None,
    stop_at: int,
) -> dict[str, Any]:  # fmt: skip
    status = run_status(paths, settings)  # again, now that no one else can change it
    if status == "done":
        summary = finished_summary(paths)
        progress(f"{method} seed {seed}: finished, skipped ({paths.summary})")
        checkpoint.drop_training_state(paths.checkpoints)
        return summary

    state = read_state(paths.checkpoints) if status == "partial" else None
    if state is not None and stop_at < run.steps and state["step"] >= stop_at:
        progress(f"{method} seed {seed}: at step {state['step']}, nothing to train before "
                 f"{stop_at}")
        return {"method": method, "seed": seed, "stopped_at": int(state["step"])}
    torch.set_num_threads(run.torch_threads)
    task = run.task()
    session = Run(paths.files(), settings)
    if status == "partial":
        where = paths.checkpoints
        model, state = checkpoint.load(where, build_model(method, hp, run, seed))
        if model.num_timesteps != state["step"]:
            raise RunError(f"checkpoint {where} is at step {state['step']} but its model at "
                           f"{model.num_timesteps}; {AFRESH}")
        session.resume(state.get("time"), int(state["records_offset"]), [state["record"]],
                       state.get("records_sha256"))
        progress(f"{method} seed {seed}: resumed at step {state['step']}")
    else:
        session.start()
        model = build_model(method, hp, run, seed)
    clock = session.clock
    machine = machine_info()
    session.provenance(machine)

    def evaluate_and_commit(step: int) -> None:
        with clock.phase("eval_s"):
            result = evaluate(sb3_policy(model, step), seed, run.eval_episodes, task)
        check_finite("returns", {"returns": np.asarray(result.returns, np.float64)}, step)
        spent = clock.totals()
        record = eval_record(
            method, seed, step, result.returns, result.lengths, max_steps=task.max_steps,
            wall_s=spent["wall_s"], cpu_s=spent["cpu_s"], device="cpu",
            **result.other_scale_fields(),
        )  # fmt: skip
        offset = session.records.size()
        state = {"step": step, "settings": settings, "records_offset": offset, "record": record,
                 "records_sha256": session.records.digest()}
        with clock.phase("checkpoint_s"):
            checkpoint.save(paths.checkpoints, model, {**state, "time": clock.totals()})
        session.records.append([record])
        session.provenance(machine)
        progress(_progress_line(record, run.steps))
        if on_checkpoint is not None:
            on_checkpoint(step)

    if status == "new":
        evaluate_and_commit(0)
    for step in run.eval_steps():
        if step <= model.num_timesteps:
            continue
        if step > stop_at:
            break
        with clock.phase("train_s"):
            model.learn(step - model.num_timesteps, reset_num_timesteps=False)
        if model.num_timesteps != step:
            raise RuntimeError(f"SB3 stopped at step {model.num_timesteps}, expected {step}")
        evaluate_and_commit(step)
    if model.num_timesteps < run.steps:
        progress(f"{method} seed {seed}: stopped at step {model.num_timesteps} of {run.steps} "
                 f"(resumable)")
        return {"method": method, "seed": seed, "stopped_at": int(model.num_timesteps)}
    if run.final_episodes:
        with clock.phase("eval_s"):
            result = evaluate_final(sb3_policy(model, run.steps), seed, run.final_episodes,
                                    task)
        spent = clock.totals()
        write_final_record(paths.final, eval_record(
            method, seed, run.steps, result.returns, result.lengths, max_steps=task.max_steps,
            wall_s=spent["wall_s"], cpu_s=spent["cpu_s"], device="cpu",
            **result.other_scale_fields()))
    return _finish(paths, settings, run, clock, out)


def _finish(
    paths: RunPaths, settings: dict[str, Any], run: RunSettings, clock: Clock, out: Path
) -> dict[str, Any]:
    records = Records(paths.records).read()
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
        "records_sha256": Records(paths.records).digest(),
        **({"final_sha256": file_sha256(paths.final)} if run.final_episodes else {}),
    }
    save_json(paths.summary, summary)
    checkpoint.drop_training_state(paths.checkpoints)
    return summary


class WorkerFailed(RuntimeError):
    """A seed's process failed; it has printed its own one-line error."""


PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def tie_to_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """End this process when its parent ends: Linux's PR_SET_PDEATHSIG (SIGKILL when the parent
    dies), plus a daemon thread that checks the parent every `poll_s` seconds where prctl is
    unavailable. A process killed mid-run resumes from its last checkpoint."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        pass  # not Linux: the watchdog below is the only tie
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent_pid:
                os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _train_process(
    method: str, seed: int, run: RunSettings, out: Path, hp: Hyperparameters | None,
    progress: Progress, parent_pid: int, stop_at: int | None = None,
) -> None:  # fmt: skip
    """Body of one seed's process: exit status 0 done (or stopped at `stop_at`), 1 failed,
    130 interrupted."""
    tie_to_parent(parent_pid)
    try:
        train_run(method, seed, run, out, hp, progress, stop_at=stop_at)
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    except (RunError, OSError) as error:
        print(f"error: {method} seed {seed}: {error}", file=sys.stderr, flush=True)
        raise SystemExit(1) from None
    except Exception as error:
        print(f"error: {method} seed {seed}: {type(error).__name__}: {error}", file=sys.stderr,
              flush=True)
        raise SystemExit(1) from None


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def train_seeds(
    method: str,
    seeds: Sequence[int],
    run: RunSettings,
    out: Path,
    workers: int = 2,
    hp: Hyperparameters | None = None,
    progress: Progress = report,
    stop_at: int | None = None,
) -> dict[int, dict[str, Any] | Exception]:
    """Train every seed, each in its own process, `workers` at a time (in-process if 1),
    to `run.steps` or, with `stop_at`, to that evaluation step (see `train_run`).

    Returns each seed's summary (`{"stopped_at": step, ...}` for a run left partial), or the
    exception that ended it (WorkerFailed for a process
    that printed its own error). Holds OUT/<method>/.lock throughout: a second command on the
    same output is refused (RunInUse). Interrupting the parent (SIGINT or SIGTERM) stops
    every running seed, and so does killing it (the workers are tied to its lifetime); each
    resumes from its last checkpoint when the command is run again. `progress` must be
    picklable when `workers > 1`.
    """
    with writer_lock(method_lock(out, method)):
        return _train_seeds_locked(method, seeds, run, out, workers, hp, progress, stop_at)


def _train_seeds_locked(
    method: str, seeds: Sequence[int], run: RunSettings, out: Path, workers: int,
    hp: Hyperparameters | None, progress: Progress, stop_at: int | None = None,
) -> dict[int, dict[str, Any] | Exception]:  # fmt: skip
    results: dict[int, dict[str, Any] | Exception] = {}
    if workers <= 1 or len(seeds) <= 1:
        for seed in seeds:
            try:
                results[seed] = train_run(method, seed, run, out, hp, progress,
                                          stop_at=stop_at)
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
                    target=_train_process,
                    args=(method, seed, run, out, hp, progress, os.getpid(), stop_at),
                    name=f"{method}-seed{seed}",
                )  # fmt: skip
                process.start()
                running[process.sentinel] = (seed, process)
            for sentinel in wait(list(running)):
                seed, process = running.pop(sentinel)
                process.join()
                summary = RunPaths.of(out, method, seed).summary
                if process.exitcode == 0 and stop_at is not None and not summary.exists():
                    results[seed] = {"method": method, "seed": seed, "stopped_at": stop_at}
                elif process.exitcode == 0:
                    results[seed] = read_summary(summary)
                elif process.exitcode == 1:
                    results[seed] = WorkerFailed(f"process exited with status {process.exitcode}")
                else:
                    results[seed] = RuntimeError(f"process exited with status {process.exitcode}")
    finally:
        for _, process in running.values():
            process.terminate()
            process.join()
        signal.signal(signal.SIGTERM, previous)
    return dict(sorted(results.items()))
