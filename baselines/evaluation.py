"""SB3 models and reference policies under the shared protocol of `env.evaluation`."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from env.evaluation import Policy, RolloutResult, rollout_batch
from env.seeds import evaluation_seeds, final_seeds
from env.task import ACT_DIM, TaskConfig
from infra.run import check_actions

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm


def sb3_policy(model: BaseAlgorithm, step: int | None = None) -> Policy:
    """Deterministic actions of `model` for observations [G, E, obs_dim], checked finite;
    observations standardised first by the model's VecNormalize statistics, if it trains
    with one (read, never updated)."""
    get = getattr(model, "get_vec_normalize_env", None)  # any object with predict() acts
    normalizer = get() if get is not None else None

    def act(obs: np.ndarray) -> np.ndarray:
        flat = obs.reshape(-1, obs.shape[-1])
        if normalizer is not None:
            flat = normalizer.normalize_obs(flat)
        actions, _ = model.predict(flat, deterministic=True)
        return check_actions(np.asarray(actions).reshape(*obs.shape[:-1], ACT_DIM), step)

    return act


def per_observation(policy: Callable[[np.ndarray], np.ndarray]) -> Policy:
    """A batched policy from a single-observation one, applied row by row in a fixed order."""

    def act(obs: np.ndarray) -> np.ndarray:
        flat = obs.reshape(-1, obs.shape[-1])
        actions = np.stack([np.asarray(policy(o), dtype=np.float32).reshape(ACT_DIM) for o in flat])
        return check_actions(actions.reshape(*obs.shape[:-1], ACT_DIM))

    return act


def evaluate(policy: Policy, run_seed: int, episodes: int, task: TaskConfig,
             oracle: bool = False) -> RolloutResult:
    """`episodes` episodes on the held-out seeds of `run_seed` (the same at every call);
    `oracle`: the actions are SurRoL's oracle's (env.evaluation.rollout_batch)."""
    return rollout_batch(policy, evaluation_seeds(run_seed, episodes)[None], task=task,
                         oracle=oracle)


def evaluate_final(policy: Policy, run_seed: int, episodes: int, task: TaskConfig,
                   oracle: bool = False) -> RolloutResult:
    """`episodes` episodes of the one-off final evaluation of run `run_seed`
    (env.seeds.final_seeds: none of them is an episode of its periodic evaluations)."""
    return rollout_batch(policy, final_seeds(run_seed, episodes)[None], task=task,
                         oracle=oracle)
