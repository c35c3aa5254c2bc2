"""The interface an offline learner implements to be trained by the shared run lifecycle
(iql.train): seed-stacked state in, state out, as in brax's training functions.

A learner is built from its hyper-parameters and the run's step budget. Its state is a pytree
of arrays with the seeds on the leading axis; the lifecycle never looks inside it, except to
checkpoint it (`to_checkpoint` / `from_checkpoint`, numpy pytrees with fixed structure).
Adding a learner: one module with a class implementing `OfflineLearner`, one `LearnerSpec` row
in iql.registry.LEARNERS (it becomes an `iql train --learner` choice, with the reward
sources it trains on).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np


class Transitions(NamedTuple):
    """The whole offline data set on the device; leading axis N."""

    observations: Any  # [N, D] float32
    actions: Any  # [N, A] float32
    rewards: Any  # [N] float32, already rescaled
    masks: Any  # [N] float32, 1 - terminal
    next_observations: Any  # [N, D] float32


Policy = Callable[[np.ndarray], np.ndarray]  # observations [S, E, D] -> actions [S, E, A]


@runtime_checkable
class OfflineLearner(Protocol):
    """What the lifecycle needs from a learner; every method works on all seeds at once."""

    name: str  # the method written into the records ("iql", "bc", ...)

    def init(self, seeds: Sequence[int], obs_dim: int, act_dim: int) -> Any:
        """Initial state of every seed, stacked on a leading axis; depends only on the seeds."""
        ...

    def train(self, state: Any, data: Any, n_updates: int) -> tuple[Any, dict[str, Any]]:
        """`n_updates` gradient steps of every seed; metrics are per-seed arrays [S]."""
        ...

    def step(self, state: Any) -> int:
        """Gradient steps done so far (the same for every seed)."""
        ...

    def policy(self, state: Any) -> Policy:
        """Deterministic evaluation policy of every seed: obs [S, E, D] -> actions [S, E, A]."""
        ...

    def policy_params(self, state: Any) -> Any:
        """The parameters `policy` needs (kept at some evaluation steps for recordings)."""
        ...

    def to_checkpoint(self, state: Any) -> Any:
        """The state as a pytree of host numpy arrays."""
        ...

    def from_checkpoint(self, tree: Any) -> Any:
        """The state from a pytree read back with the structure of `to_checkpoint(init(...))`."""
        ...


class LearnerSpec(NamedTuple):
    """One row of a learner registry: its hyper-parameter dataclass, its constructor
    `make(hyperparameters, steps, fast_compile) -> OfflineLearner`, and the reward sources
    it can train on (names of contract.dataset.REWARD_SOURCES; the first is its default)."""

    config: type
    make: Callable[..., OfflineLearner]
    rewards: tuple[str, ...]
