"""The training loop: seed-vectorised IQL chunks, periodic evaluation, JSONL records and
resumable checkpoints."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from infra.jsonl import append_jsonl, read_jsonl
from iql import checkpoint, learner
from iql.config import IQLConfig
from iql.data import OfflineData

METHOD_NAMES = {"iql": "iql", "bc": "bc", "true-reward": "iql-true-reward"}
SETTINGS_FILE = "settings.json"
RECORDS_FILE = "results.jsonl"
CHECKPOINT_FILE = "checkpoint.npz"
PATHS_DIR = "paths"
POLICIES_DIR = "policies"  # actor parameters at the path steps, for recordings
LOCK_FILE = ".lock"


class RunInUse(RuntimeError):
    """Another process is training in the same run folder."""


@dataclass(frozen=True)
class EvalBackend:
    """The evaluation functions of `env.evaluation` (injectable for tests)."""

    rollout_batch: Callable[..., Any]
    evaluation_seeds: Callable[[int, int], np.ndarray]
    eval_record: Callable[..., dict]


def env_backend() -> EvalBackend:
    """The real ActiveTrack evaluation."""
    from env import evaluation

    return EvalBackend(evaluation.rollout_batch, evaluation.evaluation_seeds,
                       evaluation.eval_record)


def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def run_settings(cfg: IQLConfig, seeds: Sequence[int], data: OfflineData,
                 dataset_path: str | os.PathLike | None = None) -> dict:
    """Everything that determines a run's results (checked again on resume, except the data
    set's path: its SHA-256 is checked instead)."""
    return {
        "config": cfg.to_dict(),
        "seeds": [int(s) for s in seeds],
        "dataset_path": None if dataset_path is None else str(Path(dataset_path).resolve()),
        "dataset_sha256": None if dataset_path is None else file_sha256(dataset_path),
        "n_transitions": len(data),
        "obs_dim": data.obs_dim,
        "act_dim": data.act_dim,
        "reward_scale": data.reward_scale,
    }


def run_status(out: str | os.PathLike, settings: dict) -> str:
    """'new', 'resume' or 'done' for output folder `out`; ValueError if it holds something else."""
    out = Path(out)
    if not out.exists():
        return "new"
    if not out.is_dir():
        raise ValueError(f"output path {out} exists and is not a folder")
    if not any(p.name != LOCK_FILE for p in out.iterdir()):
        return "new"
    if not (out / SETTINGS_FILE).is_file():
        raise ValueError(f"output folder {out} is not empty and holds no resumable IQL run")
    stored = json.loads((out / SETTINGS_FILE).read_text())
    stored.pop("dataset_path", None)  # provenance only: a moved data set may be resumed
    wanted = json.loads(json.dumps({k: v for k, v in settings.items() if k != "dataset_path"}))
    if stored != wanted:
        diff = sorted(k for k in set(stored) | set(wanted) if stored.get(k) != wanted.get(k))
        raise ValueError(f"output folder {out} holds a run with different settings ({diff})")
    if not (out / CHECKPOINT_FILE).is_file():
        return "new"  # this run was started but wrote no checkpoint yet: start it again
    with np.load(out / CHECKPOINT_FILE) as f:
        meta = json.loads(f["__meta__"].tobytes().decode())
    return "done" if meta["step"] >= settings["config"]["steps"] else "resume"


def lock_run(out: Path):
    """Exclusive lock on OUT/.lock for this process's lifetime; RunInUse if already held."""
    handle = open(out / LOCK_FILE, "a")  # kept open (and locked) until the run ends
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise RunInUse(f"run folder {out} is in use by another process") from None
    return handle


def device_data(data: OfflineData) -> learner.Batch:
    """The whole data set as device arrays."""
    return learner.Batch(
        observations=jnp.asarray(data.observations),
        actions=jnp.asarray(data.actions),
        rewards=jnp.asarray(data.rewards),
        masks=jnp.asarray(data.masks),
        next_observations=jnp.asarray(data.next_observations),
    )


class _Clock:
    """Wall and CPU seconds, accumulated over resumed segments."""

    def __init__(self, wall: float = 0.0, cpu: float = 0.0) -> None:
        self._wall0 = time.perf_counter() - wall
        self._cpu0 = time.process_time() - cpu

    def totals(self) -> dict[str, float]:
        return {"wall_s": round(time.perf_counter() - self._wall0, 3),
                "cpu_s": round(time.process_time() - self._cpu0, 3)}


def _policy(policy_fn, actor, obs_dim: int) -> Callable[[np.ndarray], np.ndarray]:
    def policy(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if obs.ndim != 3 or obs.shape[-1] != obs_dim:
            raise ValueError(f"policy expects observations [G, E, {obs_dim}], got {obs.shape}")
        return np.asarray(policy_fn(actor, obs))

    return policy


def _truncate_records(path: Path, offset: int) -> None:
    if path.exists() and path.stat().st_size > offset:
        with path.open("r+b") as f:
            f.truncate(offset)
            f.flush()
            os.fsync(f.fileno())


def _save_paths(path: Path, seeds: Sequence[int], paths: list) -> None:
    arrays = {}
    for seed, episodes in zip(seeds, paths, strict=True):
        for j, ep in enumerate(episodes):
            for name, arr in ep.items():
                arrays[f"seed{seed}_ep{j}_{name}"] = np.asarray(arr)
    checkpoint.atomic_write(path, lambda f: np.savez(f, **arrays))


def _finite_or_none(x) -> float | None:
    """JSON has no NaN/inf: a diverged loss is recorded as null."""
    x = float(x)
    return x if np.isfinite(x) else None


def read_records(out: str | os.PathLike) -> list[dict]:
    """All records of a run folder."""
    return read_jsonl(Path(out) / RECORDS_FILE)


def train(
    cfg: IQLConfig,
    data: OfflineData,
    seeds: Sequence[int],
    out: str | os.PathLike,
    backend: EvalBackend,
    *,
    dataset_path: str | os.PathLike | None = None,
    progress: bool = True,
) -> dict:
    """Train one model per seed in a single vmapped program, evaluating at `cfg.eval_steps()`.

    Writes OUT/settings.json, OUT/results.jsonl (one record per seed and evaluation step),
    OUT/checkpoint.npz (after every evaluation), OUT/paths/step_<k>.npz and the actor
    parameters at those steps in OUT/policies/step_<k>.npz. A folder holding
    an interrupted run with the same settings is resumed. Returns a short summary.
    """
    seeds = [int(s) for s in seeds]
    out = Path(out)
    settings = run_settings(cfg, seeds, data, dataset_path)
    run_status(out, settings)  # refuse a foreign folder before creating anything
    out.mkdir(parents=True, exist_ok=True)
    lock = lock_run(out)
    try:
        return _train_locked(cfg, data, seeds, out, backend, settings, progress)
    finally:
        lock.close()


def _train_locked(cfg: IQLConfig, data: OfflineData, seeds: list[int], out: Path,
                  backend: EvalBackend, settings: dict, progress: bool) -> dict:
    status = run_status(out, settings)  # again, now that no one else can change it
    records_path, ckpt_path = out / RECORDS_FILE, out / CHECKPOINT_FILE
    method = METHOD_NAMES[cfg.variant]

    states = learner.init_states(cfg, seeds, data.obs_dim, data.act_dim)
    if status == "new":
        checkpoint.atomic_write(
            out / SETTINGS_FILE,
            lambda f: f.write(json.dumps(settings, indent=1, sort_keys=True).encode()))
        _truncate_records(records_path, 0)
        clock, step = _Clock(), 0
    else:
        states, meta = checkpoint.load(ckpt_path, states)
        states = jax.tree_util.tree_map(jnp.asarray, states)
        _truncate_records(records_path, meta["records_offset"])
        if not records_path.exists() or records_path.stat().st_size < meta["records_offset"]:
            raise ValueError(f"{records_path} is shorter than its checkpoint says")
        append_jsonl(records_path, meta["records"])  # in case the crash came before
        clock, step = _Clock(meta["wall_s"], meta["cpu_s"]), int(meta["step"])
    if status == "done":
        return summarize(read_records(out), seeds)

    jdata = device_data(data)
    train_fn = learner.make_train_fn(cfg)
    policy_fn = learner.make_policy_fn(cfg)
    episode_seeds = np.stack([
        np.asarray(backend.evaluation_seeds(s, cfg.eval_episodes), np.int64) for s in seeds])
    path_steps = set(cfg.path_steps())

    def evaluate_and_commit(at: int, metrics: dict | None) -> None:
        keep = cfg.keep_paths if at in path_steps else 0
        policy = _policy(policy_fn, states.actor, data.obs_dim)
        result = backend.rollout_batch(policy, episode_seeds, keep_paths=keep)
        extra: dict[str, Any] = {}
        if keep and result.paths:
            rel = f"{PATHS_DIR}/step_{at:08d}.npz"
            (out / PATHS_DIR).mkdir(exist_ok=True)
            _save_paths(out / rel, seeds, result.paths)
            extra["paths_file"] = rel
            (out / POLICIES_DIR).mkdir(exist_ok=True)
            checkpoint.save(out / POLICIES_DIR / f"step_{at:08d}.npz",
                            jax.device_get(states.actor), {"step": at, "seeds": seeds})
        spent = clock.totals()
        records = []
        for i, seed in enumerate(seeds):
            losses = {k: _finite_or_none(v[i]) for k, v in (metrics or {}).items()}
            records.append(backend.eval_record(
                method, seed, at, result.returns[i], result.lengths[i],
                max_steps=int(getattr(result, "max_steps", 500)), variant=cfg.variant,
                losses=losses, wall_s=spent["wall_s"], cpu_s=spent["cpu_s"],
                device=jax.default_backend(), **extra))
        offset = records_path.stat().st_size if records_path.exists() else 0
        meta = {"step": at, "records_offset": offset, "records": records, **spent}
        checkpoint.save(ckpt_path, jax.device_get(states), meta)
        append_jsonl(records_path, records)
        bar.set_postfix(step=at, norm_return=f"{np.mean(result.normalized):.3f}")

    bar = tqdm(total=cfg.steps, initial=step, disable=not progress, unit="step",
               desc=f"{method} x{len(seeds)} seeds", dynamic_ncols=True)
    try:
        if status == "new":
            evaluate_and_commit(0, None)
        for target in cfg.eval_steps():
            if target <= step:
                continue
            metrics = None
            while step < target:
                n = min(cfg.updates_per_call, target - step)
                states, metrics = train_fn(states, jdata, n)
                states.step.block_until_ready()  # one host sync per chunk, for the bar
                step += n
                bar.update(n)
            if int(states.step[0]) != step:
                raise RuntimeError(f"state step {int(states.step[0])} != loop step {step}")
            evaluate_and_commit(target, jax.device_get(metrics))
    finally:
        bar.close()
    return summarize(read_records(out), seeds)


def summarize(records: list[dict], seeds: Sequence[int]) -> dict:
    """Final mean normalised return per seed and over seeds."""
    last = max(r["step"] for r in records)
    final = {r["seed"]: float(np.mean(r["normalized_returns"]))
             for r in records if r["step"] == last}
    return {"final_step": last, "final_normalized_return": final,
            "mean_final_normalized_return": float(np.mean([final[s] for s in seeds]))}
