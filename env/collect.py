"""Roll out the expert and the behaviour mixture and write D4RL-style datasets."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from contract.dataset import (
    EPISODE_KEYS,
    TRANSITION_KEYS,
    episode_lengths,
    episode_slices,
    episode_totals,
    validate,
)
from env.behaviour import MIXTURES, BehaviourPolicy, BehaviourSpec
from env.evaluation import SingleEpisode
from env.expert import ExpertConfig, ExpertPolicy
from env.seeds import expert_seeds, unlabeled_seeds
from env.task import TaskConfig
from infra.fileset import npz_writer, write_set

DATASET_KEYS = (*TRANSITION_KEYS, "env_rewards")  # written for every episode


def run_episode(
    policy: Callable[[np.ndarray], np.ndarray], seed: int, task: TaskConfig
) -> dict[str, np.ndarray]:
    """One episode's transitions as flat arrays."""
    steps = list(SingleEpisode(policy, seed, task))
    return {
        "observations": np.array([s.observation for s in steps], dtype=np.float32),
        "actions": np.array([s.action for s in steps], dtype=np.float32),
        "next_observations": np.array([s.next_observation for s in steps], dtype=np.float32),
        "env_rewards": np.array([s.reward for s in steps], dtype=np.float32),
        "terminals": np.array([s.terminated for s in steps], dtype=bool),
        "timeouts": np.array([s.truncated for s in steps], dtype=bool),
    }


def stack_episodes(episodes: list[dict[str, np.ndarray]], seeds: np.ndarray) -> dict:
    """Concatenate episodes into flat arrays with `episode_ids` and per-episode seeds."""
    flat = {k: np.concatenate([e[k] for e in episodes]) for k in episodes[0]}
    flat["episode_ids"] = np.concatenate(
        [np.full(len(e["actions"]), i, dtype=np.int64) for i, e in enumerate(episodes)]
    )
    flat["episode_seeds"] = np.asarray(seeds, dtype=np.int64)
    return flat


def episode_summary(flat: dict) -> dict:
    """Per-episode return, length and normalised return."""
    returns = episode_totals(flat["env_rewards"], flat["episode_ids"])
    lengths = episode_lengths(flat["episode_ids"])
    return {
        "returns": returns.round(6).tolist(),
        "lengths": lengths.tolist(),
        "normalized_returns": (returns / 500.0).round(6).tolist(),
    }


def mixture_plan(n_unlabeled: int, mixture: str = "mixed-v1") -> list[BehaviourSpec]:
    """Behaviour spec of each unlabeled trajectory; the mixture scaled to `n_unlabeled`."""
    chosen = MIXTURES[mixture]
    total = sum(count for _, count in chosen)
    plan: list[BehaviourSpec] = []
    for spec, count in chosen:
        plan += [spec] * count
    if n_unlabeled == total:
        return plan
    picks = np.floor(np.arange(n_unlabeled) * total / n_unlabeled).astype(int)
    return [plan[i] for i in picks]


def expert_demonstrations(seed: int, n_experts: int, task: TaskConfig) -> dict:
    """The scripted expert's demonstrations of dataset `seed` as flat arrays."""
    expert = ExpertPolicy(task, ExpertConfig())
    e_seeds = expert_seeds(seed, n_experts)
    return stack_episodes([run_episode(expert, int(s), task) for s in e_seeds], e_seeds)


def write_dataset(out_dir: str | Path, seed: int, task: TaskConfig, experts: dict,
                  unlabeled: dict, unlabeled_info: dict, started: float) -> dict[str, Path]:
    """Check both parts against the schema and write experts.npz, unlabeled.npz and their
    JSON sidecars as one file set. `unlabeled_info` adds to the unlabeled sidecar (how its
    trajectories were made)."""
    out_dir = Path(out_dir)
    common = {
        "seed": seed,
        "task": asdict(task),
        "observation_names": list(task.obs_names),
        "expert": asdict(ExpertConfig()),
        "generation_seconds": round(time.perf_counter() - started, 2),
    }
    paths = {"experts": out_dir / "experts.npz", "unlabeled": out_dir / "unlabeled.npz"}
    sidecars = {
        "experts": {**common, "kind": "expert",
                    "episode_seeds": experts["episode_seeds"].tolist(),
                    **episode_summary(experts)},
        "unlabeled": {**common, "kind": "unlabeled",
                      "episode_seeds": unlabeled["episode_seeds"].tolist(),
                      **unlabeled_info, **episode_summary(unlabeled)},
    }
    arrays = {"experts": experts, "unlabeled": unlabeled}
    for name, flat in arrays.items():
        validate(flat, name, require=DATASET_KEYS)  # what is written follows the schema
    write_set({paths[k]: (npz_writer(arrays[k]), sidecars[k]) for k in paths})
    return paths


def collect(
    out_dir: str | Path,
    seed: int = 0,
    n_experts: int = 10,
    n_unlabeled: int = 100,
    task: TaskConfig | None = None,
    progress: Callable[[str], None] | None = None,
    mixture: str = "mixed-v1",
) -> dict[str, Path]:
    """Write experts.npz, unlabeled.npz (behaviour mixture `mixture` of env.behaviour.MIXTURES)
    and their JSON sidecars into `out_dir`."""
    if mixture not in MIXTURES:
        raise ValueError(f"unknown mixture {mixture!r}; known: {', '.join(MIXTURES)}")
    task = task or TaskConfig()
    start = time.perf_counter()
    experts = expert_demonstrations(seed, n_experts, task)
    if progress:
        progress(f"{n_experts} expert demonstrations")

    u_seeds = unlabeled_seeds(seed, n_unlabeled)
    plan = mixture_plan(n_unlabeled, mixture)
    episodes = []
    for i, (episode_seed, spec) in enumerate(zip(u_seeds, plan, strict=True)):
        rng = np.random.default_rng([seed, i, 7])
        episodes.append(run_episode(BehaviourPolicy(spec, task, rng), int(episode_seed), task))
    unlabeled = stack_episodes(episodes, u_seeds)
    if progress:
        progress(f"{n_unlabeled} unlabeled trajectories")
    info = {
        "behaviour": [spec.as_dict() for spec in plan],
        "mixture": [{**spec.as_dict(), "count": c} for spec, c in MIXTURES[mixture]],
        "mixture_name": mixture,
    }
    return write_dataset(out_dir, seed, task, experts, unlabeled, info, start)


def best_episodes(flat: dict[str, np.ndarray], count: int) -> dict[str, np.ndarray]:
    """The `count` highest-return episodes of a checked dataset (contract.dataset), renumbered
    from 0 in order. Episodes are the runs of `episode_ids`.

    Like the OTR reference, demonstrations are ranked by their ground-truth return.
    """
    slices = episode_slices(flat["episode_ids"])
    n = len(slices)
    if not 0 < count <= n:
        raise ValueError(f"cannot keep {count} of {n} episodes")
    run = np.repeat(np.arange(n), [s.stop - s.start for s in slices])
    returns = episode_totals(flat["env_rewards"], flat["episode_ids"])
    keep = np.sort(np.argsort(-returns, kind="stable")[:count])
    rows = np.isin(run, keep)
    out = {k: v[rows] for k, v in flat.items() if k not in EPISODE_KEYS and k != "episode_ids"}
    out["episode_ids"] = np.searchsorted(keep, run[rows]).astype(np.int64)
    for key in EPISODE_KEYS:
        if key in flat:
            out[key] = flat[key][keep]
    return out
