"""The offline training lifecycle of every learner in iql.registry (and any other
infra.learner.OfflineLearner): seed-vectorised training chunks, periodic evaluation on the data
set's task, JSON-lines records, resumable checkpoints, provenance beside the results.

Run folder: settings.json, results.jsonl, checkpoint.npz (after every evaluation),
provenance.json (time and machine), paths/step_<k>.npz and policies/step_<k>.npz, .lock;
with a final evaluation (RunSettings.final_episodes), results.final.jsonl once the run is
finished.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from env.task import TaskConfig
from infra.fileset import file_sha256
from infra.learner import OfflineLearner
from infra.machine import machine_info
from infra.paths import FINAL_SUFFIX, repo_relative
from infra.run import (
    AFRESH,
    LOCK_FILE,
    Records,
    Run,
    RunError,
    RunFiles,
    Status,
    check_actions,
    check_finite,
    check_settings,
    drive,
    load_or_fail,
    read_settings,
    settings_digest,
)
from iql import checkpoint, learner
from iql.config import RunSettings
from iql.data import OfflineData
from iql.registry import make_learner
from iql.task import task_to_dict

SETTINGS_FILE = "settings.json"
RECORDS_FILE = "results.jsonl"
FINAL_FILE = "results" + FINAL_SUFFIX  # the finished policy's final evaluation
CHECKPOINT_FILE = "checkpoint.npz"
PATHS_DIR = "paths"
POLICIES_DIR = "policies"  # actor parameters at the path steps, for recordings
PROVENANCE_ONLY = ("dataset_path",)  # settings not compared on resume (a moved data set)


@dataclass(frozen=True)
class EvalBackend:
    """The evaluation functions of `env.evaluation` (injectable for tests)."""

    rollout_batch: Callable[..., Any]
    evaluation_seeds: Callable[[int, int], np.ndarray]
    eval_record: Callable[..., dict]
    final_seeds: Callable[[int, int], np.ndarray] | None = None  # of the final evaluation


def env_backend() -> EvalBackend:
    """The real ActiveTrack evaluation."""
    from env import evaluation

    return EvalBackend(evaluation.rollout_batch, evaluation.evaluation_seeds,
                       evaluation.eval_record, evaluation.final_seeds)


def run_settings(learner: str, rewards: str, hp: Any, run: RunSettings, seeds: Sequence[int],
                 data: OfflineData, dataset_path: str | os.PathLike | None = None,
                 task: TaskConfig | None = None) -> dict:
    """Everything that determines a run's results (checked again on resume, except the data
    set's path: its SHA-256 is checked instead)."""
    return {
        "learner": learner,
        "rewards": rewards,
        "hyperparameters": dataclasses.asdict(hp),
        "run": run.to_dict(),
        "task": task_to_dict(task or TaskConfig()),
        "seeds": [int(s) for s in seeds],
        "dataset_path": None if dataset_path is None else repo_relative(dataset_path),
        "dataset_sha256": None if dataset_path is None else file_sha256(dataset_path),
        "n_transitions": len(data),
        "obs_dim": data.obs_dim,
        "act_dim": data.act_dim,
        "reward_scale": data.reward_scale,
    }


def run_identity(settings: dict) -> str:
    """What a checkpoint records of the run it belongs to: the digest of its settings, less
    those kept for provenance only (a moved dataset is the same run)."""
    return settings_digest({k: v for k, v in settings.items() if k not in PROVENANCE_ONLY})


def read_run_settings(out: str | os.PathLike) -> dict:
    """The settings of a run folder; RunError if it has none or they are corrupt."""
    stored = read_settings(Path(out) / SETTINGS_FILE)
    if stored is None:
        raise RunError(f"{out} is not an IQL run folder (no {SETTINGS_FILE})")
    return stored


def _checkpoint_meta(path: Path) -> dict:
    def read() -> dict:
        meta = checkpoint.read_meta(path)
        for key in ("step", "records_offset", "records"):
            if key not in meta:
                raise ValueError(f"its metadata lacks {key!r}")
        return meta

    return load_or_fail(path, "checkpoint", read)


def run_status(out: str | os.PathLike, settings: dict) -> Status:
    """'new', 'partial' or 'done' for run folder `out`; RunError if it holds something else."""
    out = Path(out)
    if not out.exists():
        return "new"
    if not out.is_dir():
        raise RunError(f"output path {out} exists and is not a folder")
    if not any(p.name != LOCK_FILE for p in out.iterdir()):
        return "new"
    stored = read_settings(out / SETTINGS_FILE)
    if stored is None:
        raise RunError(f"output folder {out} is not empty and holds no resumable IQL run")
    check_settings(stored, settings, out / SETTINGS_FILE, PROVENANCE_ONLY)
    if not (out / CHECKPOINT_FILE).is_file():
        if Records(out / RECORDS_FILE).size() > 0:  # records are appended after a checkpoint
            raise RunError(f"{out / RECORDS_FILE} holds records but {out / CHECKPOINT_FILE} is "
                           f"missing: restore the checkpoint from version control, or {AFRESH}")
        return "new"  # this run was started but wrote no checkpoint yet: start it again
    meta = _checkpoint_meta(out / CHECKPOINT_FILE)
    owner = meta.get("settings_sha256")  # absent from checkpoints older than the check
    if owner is not None and owner != run_identity(settings):
        raise RunError(f"{out / CHECKPOINT_FILE} is another run's checkpoint (its settings "
                       f"differ from {out / SETTINGS_FILE}); restore this run's from version "
                       f"control, or {AFRESH}")
    return "done" if meta["step"] >= settings["run"]["steps"] else "partial"


def verify_run(out: str | os.PathLike, settings: dict) -> tuple[Status, int]:
    """(status, step) of the run in `out` once its settings are these and its records are
    what its checkpoint says it wrote (RunError naming the file otherwise); writes nothing.
    What a committed run must pass before a later sitting resumes it."""
    out = Path(out)
    status = run_status(out, settings)
    if status == "new":
        return status, 0
    meta = _checkpoint_meta(out / CHECKPOINT_FILE)
    Records(out / RECORDS_FILE).verify_finished(
        int(meta["records_offset"]), meta["records"], meta.get("records_sha256"))
    return status, int(meta["step"])


def device_data(data: OfflineData) -> learner.Batch:
    """The whole data set as device arrays."""
    return learner.Batch(
        observations=jnp.asarray(data.observations),
        actions=jnp.asarray(data.actions),
        rewards=jnp.asarray(data.rewards),
        masks=jnp.asarray(data.masks),
        next_observations=jnp.asarray(data.next_observations),
    )


def checked_policy(policy: Callable[[np.ndarray], np.ndarray], obs_dim: int, act_dim: int,
                   step: int) -> Callable[[np.ndarray], np.ndarray]:
    """`policy` with its observations' shape and its actions' shape and finiteness checked
    before the environment sees them (the environment's clipping lets NaN through)."""

    def act(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if obs.ndim != 3 or obs.shape[-1] != obs_dim:
            raise ValueError(f"policy expects observations [G, E, {obs_dim}], got {obs.shape}")
        actions = np.asarray(policy(obs))
        if actions.shape != (*obs.shape[:-1], act_dim):
            raise ValueError(f"policy returned actions {actions.shape}, expected "
                             f"{(*obs.shape[:-1], act_dim)}")
        return check_actions(actions, step)

    return act


def _save_paths(path: Path, seeds: Sequence[int], paths: list) -> None:
    arrays = {}
    for seed, episodes in zip(seeds, paths, strict=True):
        for j, ep in enumerate(episodes):
            for name, arr in ep.items():
                arrays[f"seed{seed}_ep{j}_{name}"] = np.asarray(arr)
    checkpoint.atomic_write(path, lambda f: np.savez(f, **arrays))


def read_records(out: str | os.PathLike) -> list[dict]:
    """All records of a run folder."""
    return Records(Path(out) / RECORDS_FILE).read()


def provenance_machine() -> dict[str, object]:
    """The machine, JAX device and library versions of this session."""
    return machine_info(("jax", "jaxlib", "optax", "numpy"), device=jax.default_backend(),
                        device_kind=jax.devices()[0].device_kind)


def train(
    learner: str,
    rewards: str,
    hp: Any,
    run: RunSettings,
    data: OfflineData,
    seeds: Sequence[int],
    out: str | os.PathLike,
    backend: EvalBackend,
    *,
    task: TaskConfig | None = None,
    dataset_path: str | os.PathLike | None = None,
    progress: bool = True,
    settings: dict | None = None,
    overlap_eval: bool | None = None,
    stop_at: int | None = None,
) -> dict:
    """Train `learner` (iql.registry) on reward source `rewards` (the data must hold them)
    for every seed in one vmapped program, evaluating at `run.eval_steps()` on `task`; see
    `train_learner`. `settings`, when the caller already built them with `run_settings`,
    saves hashing the dataset again."""
    fit = make_learner(learner, hp, run.steps, run.fast_compile)
    if settings is None:
        settings = run_settings(learner, rewards, hp, run, seeds, data, dataset_path, task)
    return train_learner(fit, run, data, seeds, out, backend, settings, task=task,
                         method=learner, progress=progress, overlap_eval=overlap_eval,
                         stop_at=stop_at)


def train_learner(
    fit: OfflineLearner,
    run: RunSettings,
    data: OfflineData,
    seeds: Sequence[int],
    out: str | os.PathLike,
    backend: EvalBackend,
    settings: dict,
    *,
    task: TaskConfig | None = None,
    method: str | None = None,
    progress: bool = True,
    overlap_eval: bool | None = None,
    stop_at: int | None = None,
) -> dict:
    """Train `fit` for every seed, evaluating at `run.eval_steps()` (beside training when
    `overlap_eval`, by default on an accelerator: `overlap_default`), through the shared
    lifecycle `infra.run.drive`. With `stop_at` (an evaluation step) training stops after
    that evaluation's checkpoint: the run stays partial, and a later call resumes it from
    there (a run already past it is left as it is).

    Writes OUT/settings.json, OUT/results.jsonl (one record per seed and evaluation step),
    OUT/checkpoint.npz (after every evaluation), OUT/provenance.json, OUT/paths/step_<k>.npz
    and the policy parameters at those steps in OUT/policies/step_<k>.npz. A folder holding
    an interrupted run with the same settings is resumed; one held by another process, or
    holding other settings or a corrupt file, is refused (RunError). Non-finite losses,
    actions or returns stop the run (Diverged) before anything of that evaluation is
    written. Returns a short summary.
    """
    trainer = OfflineRun(fit, run, data, [int(s) for s in seeds], Path(out), backend,
                         settings, task, method or fit.name, progress,
                         overlap_default() if overlap_eval is None else overlap_eval)
    return drive(trainer, run.eval_steps(), run.steps, stop_at)


def final_missing(out: Path, run: RunSettings) -> bool:
    """Whether the run asks for a final evaluation that its folder does not hold yet."""
    return bool(run.final_episodes) and not (out / FINAL_FILE).exists()


def overlap_default() -> bool:
    """Whether evaluation runs beside training by default: on an accelerator, where the host's
    numpy rollouts would otherwise leave the device idle; not on the CPU, where both would
    share the same cores."""
    return jax.default_backend() != "cpu"


class OfflineRun:
    """One offline run folder as an `infra.run.Trainer`: every seed's states in one
    vectorised program. With `overlap`, the evaluation of step k (of its own immutable
    states) runs in a thread while the device trains towards the next evaluation; commits
    stay in step order, since each waits for the one before, and nothing of a later step is
    written before an earlier evaluation has passed its checks."""

    def __init__(self, fit: OfflineLearner, run: RunSettings, data: OfflineData,
                 seeds: list[int], out: Path, backend: EvalBackend, settings: dict,
                 task: TaskConfig | None, method: str, progress: bool, overlap: bool) -> None:
        self.fit, self.run, self.data, self.seeds, self.out = fit, run, data, seeds, out
        self.backend, self.settings, self.task, self.method = backend, settings, task, method
        self.progress, self.overlap = progress, overlap
        self.files = RunFiles.in_folder(out, RECORDS_FILE)
        self.lock = self.files.lock
        self.session = Run(self.files, settings)
        self.ckpt_path = out / CHECKPOINT_FILE

    def status(self) -> Status:
        return run_status(self.out, self.settings)

    def committed_step(self) -> int:
        meta = _checkpoint_meta(self.ckpt_path)
        self.session.records.verify_finished(
            int(meta["records_offset"]), meta["records"], meta.get("records_sha256"))
        return int(meta["step"])

    def final_missing(self) -> bool:
        return final_missing(self.out, self.run)

    def done(self) -> dict:
        self.committed_step()  # its records must be what it wrote
        return self.finish()

    def stopped(self, step: int) -> dict:
        return self.finish()

    def finish(self) -> dict:
        return summarize(self.session.records.read(), self.seeds)

    def open(self, status: Status) -> int:
        self.out.mkdir(parents=True, exist_ok=True)
        self.states = self.fit.init(self.seeds, self.data.obs_dim, self.data.act_dim)
        step = 0
        if status == "new":
            self.session.start()
        else:
            template = self.fit.to_checkpoint(self.states)
            tree, meta = load_or_fail(self.ckpt_path, "checkpoint",
                                      lambda: checkpoint.load(self.ckpt_path, template))
            self.states = self.fit.from_checkpoint(tree)
            self.session.resume(meta.get("time", meta), int(meta["records_offset"]),
                                meta["records"], meta.get("records_sha256"))
            step = int(meta["step"])
        self.machine = provenance_machine()
        self.session.provenance(self.machine)
        self.jdata = device_data(self.data)
        self.episode_seeds = np.stack([
            np.asarray(self.backend.evaluation_seeds(s, self.run.eval_episodes), np.int64)
            for s in self.seeds])
        self.path_steps = set(self.run.path_steps())
        self.metrics: dict | None = None
        self.pool = ThreadPoolExecutor(max_workers=1) if self.overlap else None
        self.pending: list[Future] = []
        self.bar = tqdm(total=self.run.steps, initial=step, disable=not self.progress,
                        unit="step", desc=f"{self.method} x{len(self.seeds)} seeds",
                        dynamic_ncols=True)
        return step

    def train(self, step: int, target: int) -> None:
        while step < target:
            n = min(self.run.updates_per_call, target - step)
            with self.session.clock.phase("train_s"):
                self.states, metrics = self.fit.train(self.states, self.jdata, n)
                self.metrics = jax.device_get(metrics)  # one host sync per chunk
            step += n
            check_finite("losses", self.metrics, step)
            self.bar.update(n)
        if self.fit.step(self.states) != step:
            raise RuntimeError(f"state step {self.fit.step(self.states)} != loop step {step}")

    def commit(self, step: int) -> None:
        self._wait()
        metrics = self.metrics if step else None
        if self.pool is None:
            self._evaluate_and_commit(step, self.states, metrics)
        else:  # a copy: the next training call donates (invalidates) the state buffers
            snapshot = jax.tree_util.tree_map(jnp.copy, self.states)
            self.pending.append(self.pool.submit(self._evaluate_and_commit, step, snapshot,
                                                 metrics))

    def _wait(self) -> None:
        while self.pending:
            self.pending.pop().result()

    def close(self) -> None:
        try:
            self._wait()
        finally:
            if self.pool is not None:
                self.pool.shutdown(wait=True)  # an in-flight commit finishes (or fails) whole
            self.bar.close()

    def final(self) -> None:
        _final_evaluation(self.fit, self.states, self.run, self.data, self.seeds, self.out,
                          self.backend, self.task, self.method, self.session.clock)

    def _evaluate_and_commit(self, at: int, states: Any, metrics: dict | None) -> None:
        out, run, session, clock, seeds = (self.out, self.run, self.session,
                                           self.session.clock, self.seeds)
        keep = run.keep_paths if at in self.path_steps else 0
        policy = checked_policy(self.fit.policy(states), self.data.obs_dim, self.data.act_dim,
                                at)
        with clock.phase("eval_s"):
            result = self.backend.rollout_batch(policy, self.episode_seeds, keep_paths=keep,
                                                task=self.task)
        check_finite("returns", {"returns": np.asarray(result.returns, np.float64)}, at)
        extra: dict[str, Any] = {}
        if keep and result.paths:
            rel = f"{PATHS_DIR}/step_{at:08d}.npz"
            (out / PATHS_DIR).mkdir(exist_ok=True)
            _save_paths(out / rel, seeds, result.paths)
            extra["paths_file"] = rel
            (out / POLICIES_DIR).mkdir(exist_ok=True)
            checkpoint.save(out / POLICIES_DIR / f"step_{at:08d}.npz",
                            self.fit.policy_params(states), {"step": at, "seeds": seeds})
        spent = clock.totals()
        records = []
        for i, seed in enumerate(seeds):
            losses = {k: float(v[i]) for k, v in (metrics or {}).items()}
            records.append(self.backend.eval_record(
                self.method, seed, at, result.returns[i], result.lengths[i],
                max_steps=int(getattr(result, "max_steps", 500)),
                losses=losses, wall_s=spent["wall_s"], cpu_s=spent["cpu_s"],
                device=jax.default_backend(), **extra,
                **(result.other_scale_fields(i) if hasattr(result, "other_scale_fields") else {})))
        meta = {"step": at, "records_offset": session.records.size(), "records": records,
                "records_sha256": session.records.digest(), "time": spent,
                "settings_sha256": run_identity(session.settings)}
        with clock.phase("checkpoint_s"):
            checkpoint.save(self.ckpt_path, self.fit.to_checkpoint(states), meta)
        session.records.append(records)
        session.provenance(self.machine)
        self.bar.set_postfix(step=at, norm_return=f"{np.mean(result.normalized):.3f}")


def _final_evaluation(fit: OfflineLearner, states: Any, run: RunSettings, data: OfflineData,
                      seeds: list[int], out: Path, backend: EvalBackend,
                      task: TaskConfig | None, method: str, clock: Any) -> None:
    """Evaluate the finished policy of every seed on `run.final_episodes` episodes of its
    own that no periodic evaluation used, into OUT/results.final.jsonl (written whole)."""
    if backend.final_seeds is None:
        raise RunError("this evaluation backend has no final-evaluation episodes")
    episode_seeds = np.stack([np.asarray(backend.final_seeds(s, run.final_episodes), np.int64)
                              for s in seeds])
    policy = checked_policy(fit.policy(states), data.obs_dim, data.act_dim, run.steps)
    with clock.phase("eval_s"):
        result = backend.rollout_batch(policy, episode_seeds, task=task)
    check_finite("returns", {"returns": np.asarray(result.returns, np.float64)}, run.steps)
    spent = clock.totals()
    records = [backend.eval_record(
        method, seed, run.steps, result.returns[i], result.lengths[i],
        max_steps=int(getattr(result, "max_steps", 500)), wall_s=spent["wall_s"],
        cpu_s=spent["cpu_s"], device=jax.default_backend(),
        **(result.other_scale_fields(i) if hasattr(result, "other_scale_fields") else {}))
        for i, seed in enumerate(seeds)]
    Records(out / FINAL_FILE).write_all(records)


def summarize(records: list[dict], seeds: Sequence[int]) -> dict:
    """Final mean normalised return per seed and over seeds."""
    last = max(r["step"] for r in records)
    final = {r["seed"]: float(np.mean(r["normalized_returns"]))
             for r in records if r["step"] == last}
    return {"final_step": last, "final_normalized_return": final,
            "mean_final_normalized_return": float(np.mean([final[s] for s in seeds]))}
