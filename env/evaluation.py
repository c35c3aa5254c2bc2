"""The evaluation protocol shared by every method, and its result-record schema.

A policy is evaluated on held-out episodes (`env.seeds.evaluation_seeds`), all stepped
together in one `BatchedActiveTrack`. Results are written as JSON lines, one record per
(method, seed, training step), in the schema of `eval_record`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from env.batched import BatchedActiveTrack
from env.seeds import evaluation_seeds, final_seeds
from env.task import TaskConfig, reward, surrol_reward
from infra.jsonl import jsonable
from infra.run import Records

SCHEMA_VERSION = 1
Policy = Callable[[np.ndarray], np.ndarray]

__all__ = [
    "RolloutResult",
    "eval_record",
    "evaluation_seeds",
    "final_seeds",
    "rollout_batch",
    "write_final_record",
]


@dataclass
class RolloutResult:
    """Outcome of a batch of episodes laid out as [G groups, E episodes]."""

    returns: np.ndarray  # float64 [G, E]
    lengths: np.ndarray  # int64 [G, E]
    max_steps: int
    paths: list[list[dict[str, np.ndarray]]] = field(default_factory=list)
    # returns [G, E] on the other reward scale, where the task makes it meaningful
    other_returns: dict[str, np.ndarray] = field(default_factory=dict)

    def other_scale_fields(self, group: int | None = None) -> dict[str, list[float]]:
        """`normalized_returns_<scale>` record fields of the other scale (all groups, or one)."""
        fields = {}
        for scale, returns in self.other_returns.items():
            rows = returns if group is None else returns[group]
            fields[f"normalized_returns_{scale}"] = [
                float(r) / self.max_steps for r in np.asarray(rows).reshape(-1)]
        return fields

    @property
    def normalized(self) -> np.ndarray:
        """Return divided by the maximum attainable return (1 per step for max_steps)."""
        return self.returns / self.max_steps


def other_scale(task: TaskConfig) -> str | None:
    """The reward scale besides the task's own that an evaluation also reports: the paper's
    formula on SurRoL's reward; SurRoL's on the paper's where SurRoL's roll controller makes
    its w_z meaningful; none otherwise."""
    if task.reward == "surrol":
        return "paper"
    return "surrol" if task.roll == "surrol" else None


@dataclass
class Transition:
    """One step of a single episode: what the policy saw, did and got."""

    observation: np.ndarray
    action: np.ndarray
    next_observation: np.ndarray
    reward: float
    terminated: bool
    truncated: bool


class SingleEpisode:
    """One seeded episode stepped with `policy`; iterating yields its transitions.

    `sim` is the one-environment simulator, readable between steps (e.g. to render it).
    Actions are cast to float32 and clipped to [-1, 1] before the step, as stored in datasets.
    A policy with a true `oracle_called` attribute after a call made that action with
    SurRoL's oracle (env.expert.ExpertPolicy, env.behaviour.BehaviourPolicy).
    """

    def __init__(self, policy: Callable[[np.ndarray], np.ndarray], seed: int,
                 task: TaskConfig | None = None) -> None:
        self.policy = policy
        self.sim = BatchedActiveTrack(1, task)
        self.observation = self.sim.reset(np.array([seed]))[0]

    def __iter__(self):
        while self.sim.active[0]:
            obs = self.observation
            action = np.clip(np.asarray(self.policy(obs), dtype=np.float32).reshape(3), -1.0, 1.0)
            oracle = np.array([bool(getattr(self.policy, "oracle_called", False))])
            next_obs, reward, terminated, truncated, _ = self.sim.step(action[None], oracle)
            self.observation = next_obs[0]
            yield Transition(obs, action, next_obs[0], float(reward[0]), bool(terminated[0]),
                             bool(truncated[0]))


def rollout_batch(
    policy: Policy,
    episode_seeds: np.ndarray,
    *,
    keep_paths: int = 0,
    task: TaskConfig | None = None,
    oracle: bool = False,
) -> RolloutResult:
    """Run one episode per seed with `policy` until every episode has ended.

    `episode_seeds` has shape [G, E]; `policy` gets observations [G, E, obs_dim] (float32)
    and returns actions [G, E, 3]. Actions of finished episodes are ignored. With
    `keep_paths = k`, the cube's xy path and the camera's aim point on the cube plane are
    kept for the first k episodes of each group. `oracle`: every action is SurRoL's
    oracle's (it damps w_z; see BatchedActiveTrack.update_wz).
    """
    seeds = np.asarray(episode_seeds, dtype=np.int64)
    if seeds.ndim != 2:
        raise ValueError(f"episode_seeds must have shape [G, E], got {seeds.shape}")
    groups, episodes = seeds.shape
    sim = BatchedActiveTrack(groups * episodes, task)
    obs = sim.reset(seeds.reshape(-1))
    oracle_rows = np.full(groups * episodes, oracle)
    returns = np.zeros(groups * episodes)
    other = other_scale(sim.task)
    other_returns = np.zeros(groups * episodes)
    lengths = np.zeros(groups * episodes, dtype=np.int64)
    kept = [i * episodes + j for i in range(groups) for j in range(min(keep_paths, episodes))]
    cube_xy: list[list[np.ndarray]] = [[] for _ in kept]
    aim_xy: list[list[np.ndarray]] = [[] for _ in kept]

    def record(state: dict[str, np.ndarray], mask: np.ndarray) -> None:
        from env.geometry import aim_point

        if not kept:
            return
        aims = aim_point(state["eye"], state["rotation"][:, :, 2], sim.task.cube_height)
        for slot, env_index in enumerate(kept):
            if mask[env_index]:
                cube_xy[slot].append(state["cube"][env_index, :2].copy())
                aim_xy[slot].append(aims[env_index, :2].copy())

    record(sim.observe(), np.ones(len(returns), dtype=bool))
    while sim.active.any():
        running = sim.active.copy()
        actions = np.asarray(policy(obs.reshape(groups, episodes, -1)), dtype=np.float32)
        obs, rewards, _, _, state = sim.step(actions.reshape(groups * episodes, -1), oracle_rows)
        returns += np.where(running, rewards, 0.0)
        if other == "paper":
            alt = reward(state["point"], state["theta"], sim.task.misorientation_weight)
            other_returns += np.where(running, alt, 0.0)
        elif other == "surrol":
            other_returns += np.where(running, surrol_reward(state["point"], sim.wz), 0.0)
        lengths += running
        record(state, running)

    paths: list[list[dict[str, np.ndarray]]] = [[] for _ in range(groups)]
    for slot, env_index in enumerate(kept):
        paths[env_index // episodes].append(
            {"cube_xy": np.array(cube_xy[slot]), "aim_xy": np.array(aim_xy[slot])}
        )
    return RolloutResult(
        returns=returns.reshape(groups, episodes),
        lengths=lengths.reshape(groups, episodes),
        max_steps=sim.task.max_steps,
        paths=paths if kept else [],
        other_returns={} if other is None else {other: other_returns.reshape(groups, episodes)},
    )


def eval_record(
    method: str,
    seed: int,
    step: int,
    returns: Sequence[float] | np.ndarray,
    lengths: Sequence[int] | np.ndarray,
    *,
    max_steps: int = 500,
    **extra: object,
) -> dict:
    """One evaluation as a JSON-serialisable record of the shared schema."""
    returns = [float(r) for r in np.asarray(returns).reshape(-1)]
    lengths = [int(n) for n in np.asarray(lengths).reshape(-1)]
    if len(returns) != len(lengths):
        raise ValueError("returns and lengths must have the same number of episodes")
    record = {
        "schema": SCHEMA_VERSION,
        "method": method,
        "seed": int(seed),
        "step": int(step),
        "returns": returns,
        "lengths": lengths,
        "normalized_returns": [r / max_steps for r in returns],
    }
    for key, value in extra.items():
        record[key] = jsonable(value)
    return record


def write_final_record(path: str | os.PathLike, record: dict) -> None:
    """Write the final evaluation's record of one run (one JSON line, atomically)."""
    Records(Path(path)).write_all([record])
