"""Train SAC or DDPG (stable-baselines3, or its JAX port sbx) on ActiveTrack, one seed per
process.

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
from infra.machine import limit_xla_threads
from infra.run import (
    AFRESH,
    Records,
    Run,
    RunError,
    Status,
    check_finite,
    drive,
    writer_lock,
)

Progress = Callable[[str], None]


def algorithm(method: str, library: str) -> type[OffPolicyAlgorithm]:
    """The class of `method` ("sac", "ddpg") in `library` ("sb3", "sbx"); sbx is imported
    only when asked for."""
    if library == "sbx":
        import sbx

        return {"sac": sbx.SAC, "ddpg": sbx.DDPG}[method]
    import stable_baselines3

    return {"sac": stable_baselines3.SAC, "ddpg": stable_baselines3.DDPG}[method]


def limit_threads(threads: int, library: str) -> None:
    """Run the learner's maths on `threads` threads: torch's (process-wide) and, for sbx
    with one thread, XLA's (through XLA_FLAGS, read when JAX first runs in this process)."""
    torch.set_num_threads(threads)
    if library == "sbx":
        limit_xla_threads(threads)


def report(line: str) -> None:
    """Default progress output: one flushed line on stdout (also from worker processes)."""
    print(line, flush=True)


def build_model(method: str, hp: Hyperparameters, run: RunSettings, seed: int,
                env: VecEnv | None = None) -> OffPolicyAlgorithm:
    """A fresh model of `hp.library` on its own training env (or `env`; standardised by a
    VecNormalize where `hp` asks for it), seeded with the run seed, on the CPU.

    Also limits the maths to `run.torch_threads` threads (`limit_threads`).
    """
    limit_threads(run.torch_threads, hp.library)
    env = env if env is not None else make_vec_env(run.task())
    normalizer = hp.normalizer_kwargs()
    if normalizer is not None:
        env = VecNormalize(env, **normalizer)
    return silenced(algorithm(method, hp.library)(
        "MlpPolicy",
        env,
        seed=seed,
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
    """Train one seed to `run.steps` env steps (resuming if it can) through the shared
    lifecycle `infra.run.drive`, and return its summary.

    With `stop_at` (an evaluation step) training stops after that evaluation's checkpoint
    and the run stays partial, to be resumed later; the return value is then
    `{"method", "seed", "stopped_at"}`. `on_checkpoint(step)` is called after each
    committed checkpoint (tests use it to interrupt a run).
    """
    hp = hp or default_hyperparameters(method)
    trainer = OnlineRun(method, seed, run, Path(out), hp, progress, on_checkpoint)
    return drive(trainer, run.eval_steps(), run.steps, stop_at)


class OnlineRun:
    """One SB3 seed's run as an `infra.run.Trainer`: OUT/<method>/seed<k>.* and its
    checkpoint folder (baselines.run_state.RunPaths)."""

    def __init__(self, method: str, seed: int, run: RunSettings, out: Path,
                 hp: Hyperparameters, progress: Progress,
                 on_checkpoint: Callable[[int], None] | None) -> None:
        self.method, self.seed, self.run, self.out, self.hp = method, seed, run, out, hp
        self.progress, self.on_checkpoint = progress, on_checkpoint
        self.paths = RunPaths.of(out, method, seed)
        self.lock = self.paths.lock
        self.settings = run_settings(method, seed, hp, run)
        self.session = Run(self.paths.files(), self.settings)
        self.task = run.task()

    def status(self) -> Status:
        return run_status(self.paths, self.settings)

    def committed_step(self) -> int:
        state = read_state(self.paths.checkpoints)
        assert state is not None  # a partial run has one
        self.session.records.verify_finished(int(state["records_offset"]), [state["record"]],
                                             state.get("records_sha256"))
        return int(state["step"])

    def final_missing(self) -> bool:
        return (bool(self.run.final_episodes) and not self.paths.summary.exists()
                and not self.paths.final.exists())

    def done(self) -> dict[str, Any]:
        summary = finished_summary(self.paths)
        self.progress(f"{self.method} seed {self.seed}: finished, skipped ({self.paths.summary})")
        checkpoint.drop_training_state(self.paths.checkpoints)
        return summary

    def stopped(self, step: int) -> dict[str, Any]:
        self.progress(f"{self.method} seed {self.seed}: stopped at step {step} of "
                      f"{self.run.steps} (resumable)")
        return {"method": self.method, "seed": self.seed, "stopped_at": int(step)}

    def open(self, status: Status) -> int:
        limit_threads(self.run.torch_threads, self.hp.library)
        if status == "new":
            self.session.start()
            self.model = build_model(self.method, self.hp, self.run, self.seed)
        else:
            where = self.paths.checkpoints
            self.model, state = checkpoint.load(
                where, build_model(self.method, self.hp, self.run, self.seed))
            if self.model.num_timesteps != state["step"]:
                raise RunError(f"checkpoint {where} is at step {state['step']} but its model "
                               f"at {self.model.num_timesteps}; {AFRESH}")
            self.session.resume(state.get("time"), int(state["records_offset"]),
                                [state["record"]], state.get("records_sha256"))
            self.progress(f"{self.method} seed {self.seed}: resumed at step {state['step']}")
        self.machine = machine_info(self.hp.library)
        self.session.provenance(self.machine)
        return int(self.model.num_timesteps)

    def train(self, step: int, target: int) -> None:
        with self.session.clock.phase("train_s"):
            self.model.learn(target - self.model.num_timesteps, reset_num_timesteps=False)
        if self.model.num_timesteps != target:
            raise RuntimeError(f"SB3 stopped at step {self.model.num_timesteps}, expected "
                               f"{target}")

    def _record(self, step: int, result: Any) -> dict[str, Any]:
        spent = self.session.clock.totals()
        return eval_record(
            self.method, self.seed, step, result.returns, result.lengths,
            max_steps=self.task.max_steps, wall_s=spent["wall_s"], cpu_s=spent["cpu_s"],
            device="cpu", **self._library(), **result.other_scale_fields(),
        )  # fmt: skip

    def _library(self) -> dict[str, str]:
        """The record's `library` field: named for sbx; an SB3 record, as before sbx came
        in, leaves it out."""
        return {} if self.hp.library == "sb3" else {"library": self.hp.library}

    def commit(self, step: int) -> None:
        clock, session = self.session.clock, self.session
        with clock.phase("eval_s"):
            result = evaluate(sb3_policy(self.model, step), self.seed, self.run.eval_episodes,
                              self.task)
        check_finite("returns", {"returns": np.asarray(result.returns, np.float64)}, step)
        record = self._record(step, result)
        state = {"step": step, "settings": self.settings,
                 "records_offset": session.records.size(), "record": record,
                 "records_sha256": session.records.digest()}
        with clock.phase("checkpoint_s"):
            checkpoint.save(self.paths.checkpoints, self.model, {**state, "time": clock.totals()})
        session.records.append([record])
        session.provenance(self.machine)
        self.progress(_progress_line(record, self.run.steps))
        if self.on_checkpoint is not None:
            self.on_checkpoint(step)

    def close(self) -> None:
        pass

    def final(self) -> None:
        with self.session.clock.phase("eval_s"):
            result = evaluate_final(sb3_policy(self.model, self.run.steps), self.seed,
                                    self.run.final_episodes, self.task)
        write_final_record(self.paths.final, self._record(self.run.steps, result))

    def finish(self) -> dict[str, Any]:
        paths, run = self.paths, self.run
        records = Records(paths.records).read()
        steps = [r["step"] for r in records]
        if steps != list(run.eval_steps()):
            raise RuntimeError(f"{paths.records} has evaluations at {steps}")
        spent = self.session.clock.totals()
        final = np.asarray(records[-1]["normalized_returns"])
        model = checkpoint.model_path(paths.checkpoints)
        summary = {
            "method": self.settings["method"],
            "seed": self.settings["seed"],
            "finished": True,
            "steps": run.steps,
            "evaluations": len(records),
            "final_normalized_mean": float(final.mean()),
            **spent,
            "train_env_steps_per_s": round(run.steps / max(spent["train_s"], 1e-9), 2),
            "machine": machine_info(self.hp.library),
            "model": str(model.relative_to(self.out)) if model is not None else None,
            "settings": self.settings,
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
