"""Split flat D4RL-style arrays into episodes and back (episode runs: contract.dataset)."""

from __future__ import annotations

import numpy as np

from contract.dataset import episode_slices

__all__ = ["episode_slices", "split"]


def split(array: np.ndarray, slices: list[slice]) -> list[np.ndarray]:
    """Per-episode views of a flat array."""
    return [array[s] for s in slices]
