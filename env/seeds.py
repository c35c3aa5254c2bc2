"""Disjoint ranges of episode seeds for datasets and evaluation.

Every episode is identified by its seed. Dataset episodes and evaluation episodes are drawn
from disjoint ranges, so a policy is never evaluated on an episode it was trained on.
"""

from __future__ import annotations

import numpy as np

from infra.seeds import MAX_SEED

BLOCK = 1000  # episodes per (purpose, seed) block
EXPERT_BASE = 0
UNLABELED_BASE = 1_000_000
EVAL_BASE = 2_000_000


def _block(base: int, seed: int, count: int) -> np.ndarray:
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be in [0, {MAX_SEED}], got {seed}")
    if not 0 < count <= BLOCK:
        raise ValueError(f"episode count must be in [1, {BLOCK}], got {count}")
    return base + BLOCK * seed + np.arange(count, dtype=np.int64)


def expert_seeds(seed: int, count: int) -> np.ndarray:
    """Episode seeds of the expert demonstrations of dataset `seed`."""
    return _block(EXPERT_BASE, seed, count)


def unlabeled_seeds(seed: int, count: int) -> np.ndarray:
    """Episode seeds of the unlabeled trajectories of dataset `seed`."""
    return _block(UNLABELED_BASE, seed, count)


def evaluation_seeds(run_seed: int, n_episodes: int) -> np.ndarray:
    """Held-out episode seeds used at every evaluation of training run `run_seed`."""
    return _block(EVAL_BASE, run_seed, n_episodes)


FINAL_OFFSET = BLOCK // 2  # the final evaluation's episodes: the second half of the block


def final_seeds(run_seed: int, n_episodes: int) -> np.ndarray:
    """Episode seeds of the one-off evaluation of run `run_seed`'s finished policy: the
    second half of its evaluation block, so disjoint from the periodic evaluations' episodes
    (which must then number at most FINAL_OFFSET) and from every dataset."""
    if not 0 < n_episodes <= BLOCK - FINAL_OFFSET:
        raise ValueError(f"final evaluation episodes must be in [1, {BLOCK - FINAL_OFFSET}], "
                         f"got {n_episodes}")
    return _block(EVAL_BASE, run_seed, BLOCK)[FINAL_OFFSET:FINAL_OFFSET + n_episodes]
