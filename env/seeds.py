"""Disjoint ranges of episode seeds for datasets and evaluation.

Every episode is identified by its seed. Dataset episodes and evaluation episodes are drawn
from disjoint ranges, so a policy is never evaluated on an episode it was trained on.
"""

from __future__ import annotations

import re

import numpy as np

BLOCK = 1000  # episodes per (purpose, seed) block
EXPERT_BASE = 0
UNLABELED_BASE = 1_000_000
EVAL_BASE = 2_000_000
MAX_SEED = 999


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


def parse_seed_list(text: str) -> list[int]:
    """'0-9', '3', '0,2,5' or '0-4,7' -> sorted distinct seeds in [0, MAX_SEED]; ValueError
    naming the problem otherwise."""
    seeds: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise ValueError(f"bad seed range {text!r} (use e.g. 0-9 or 0,3,5)")
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if hi < lo:
            raise ValueError(f"bad seed range {part.strip()!r}: end before start")
        seeds.extend(range(lo, hi + 1))
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seed list {text!r} repeats a seed")
    if max(seeds) > MAX_SEED:
        raise ValueError(f"seeds must be in [0, {MAX_SEED}], got {max(seeds)}")
    return sorted(seeds)
