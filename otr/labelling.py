"""OTR reward labelling: trajectories and expert demonstrations in, per-step rewards out.

Every (trajectory, expert) pair is one entropic OT problem with uniform marginals over the
valid steps. Trajectories are padded to the longest one and experts to the longest
expert; padded steps carry zero weight. Pairs are solved `chunk_size` at a time by two
jitted stages (cost matrices, then Sinkhorn and readout), at most `workers` chunks at
once, so the O(n*m) working memory is bounded by the chunk, not by the dataset:
about workers * 3 * chunk_size * N_max * M_max * itemsize bytes (cost matrix, kernel and
one temporary of that shape per chunk in flight), plus O(B * E * N_max) for the
per-pair rewards.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from contract.dataset import validate
from otr import costs, rewards
from otr.atoms import atoms, pad, standardize
from otr.config import OTRConfig
from otr.episodes import split
from otr.problem import LinearProblem, uniform_weights
from otr.sinkhorn import Sinkhorn, coupling, log_domain
from otr.validation import InputError, check_same_dim, check_trajectories

CPU_CHUNK = 4
ACCELERATOR_CHUNK = 64
CPU_WORKERS = 2
METHODS = ("stabilized", "log")


@dataclasses.dataclass(frozen=True)
class RewardOutput:
    """Padded result: rewards [B, N] of the winning expert, expert_index [B],
    scores [B, E] (summed reward against each expert), marginal_error [B, E] (L1 column
    error of each OT solve), n_absorptions [B, E] (stabilisation kernel rebuilds)."""

    rewards: np.ndarray
    expert_index: np.ndarray
    scores: np.ndarray
    marginal_error: np.ndarray
    n_absorptions: np.ndarray


def default_chunk_size(config: OTRConfig) -> int:
    """`config.chunk_size`, or 4 pairs on CPU (cache-sized) and 64 on accelerators."""
    if config.chunk_size is not None:
        return config.chunk_size
    return CPU_CHUNK if jax.default_backend() == "cpu" else ACCELERATOR_CHUNK


def default_workers(config: OTRConfig) -> int:
    """`config.workers`, or 2 chunks in flight on CPU and 1 on accelerators."""
    if config.workers is not None:
        return config.workers
    return CPU_WORKERS if jax.default_backend() == "cpu" else 1


def memory_bound_bytes(n_max: int, m_max: int, config: OTRConfig) -> int:
    """Documented bound on the O(n*m) working memory (all chunks in flight)."""
    itemsize = np.dtype(config.dtype).itemsize
    per_chunk = 3 * default_chunk_size(config) * n_max * m_max * itemsize
    return default_workers(config) * per_chunk


@jax.jit
def _gather(
    x: Array, x_mask: Array, y: Array, y_mask: Array, ti: Array, ei: Array
) -> tuple[Array, Array, Array, Array]:
    return x[ti], x_mask[ti], y[ei], y_mask[ei]


@functools.partial(jax.jit, static_argnames=("cost_name", "ridge"))
def _chunk_problem(
    x: Array, x_mask: Array, y: Array, y_mask: Array, cost_name: str, ridge: float
) -> tuple[Array, Array, Array]:
    """Cost matrices [C, N, M] and uniform marginals of one chunk of pairs."""
    cost = costs.pairwise(x, y, cost_name, ridge)
    return cost, uniform_weights(x_mask, cost.dtype), uniform_weights(y_mask, cost.dtype)


@functools.partial(jax.jit, static_argnames=("solver",))
def _chunk_rewards(
    cost: Array, a: Array, b: Array, alpha: Array, beta: Array, solver: tuple
) -> tuple[Array, Array, Array]:
    """Squashed per-step rewards [C, N], marginal errors [C] and absorptions [C].

    solver: (method, epsilon, iterations, tolerance, check_every, absorb_threshold); alpha
    and beta are traced, so changing them does not recompile.
    """
    method, epsilon, iterations, tolerance, check_every, absorb_threshold = solver
    prob = LinearProblem(cost, a, b, epsilon)
    if method == "log":
        out = log_domain(prob, iterations, tolerance, check_every)
    else:
        out = Sinkhorn(iterations, tolerance, check_every, absorb_threshold)(prob)
    r = rewards.squash(out.row_cost, prob.row_mask, alpha, beta)
    return r, out.error, out.n_absorptions


def _solver_key(config: OTRConfig, method: str) -> tuple:
    return (method, config.epsilon, config.iterations, config.tolerance, config.check_every,
            config.absorb_threshold)


def _precision(config: OTRConfig) -> contextlib.AbstractContextManager:
    return jax.enable_x64(True) if config.dtype == "float64" else contextlib.nullcontext()


def otr_rewards(
    x: np.ndarray,
    x_mask: np.ndarray,
    y: np.ndarray,
    y_mask: np.ndarray,
    config: OTRConfig | None = None,
    method: str = "stabilized",
) -> RewardOutput:
    """OTR rewards of padded trajectories x [B, N, D] (mask [B, N]) against padded experts
    y [E, M, D] (mask [E, M]). method: "stabilized" (default) or "log" (reference).

    Each mask row must have at least one True entry. Deterministic: each pair is computed
    the same way whatever the chunking or number of workers.
    """
    config = config or OTRConfig()
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}")
    for name, mask in (("x_mask", x_mask), ("y_mask", y_mask)):
        if not np.all(np.any(np.asarray(mask), axis=-1)):
            raise InputError(f"{name}: a trajectory has no valid step (zero-length)")
    with _precision(config):
        return _otr_rewards(x, x_mask, y, y_mask, config, method)


def _otr_rewards(
    x: np.ndarray,
    x_mask: np.ndarray,
    y: np.ndarray,
    y_mask: np.ndarray,
    config: OTRConfig,
    method: str,
) -> RewardOutput:
    x, y = jnp.asarray(x, config.dtype), jnp.asarray(y, config.dtype)
    x_mask, y_mask = jnp.asarray(x_mask, bool), jnp.asarray(y_mask, bool)
    if config.standardize:
        x, y = standardize(x, x_mask, y, y_mask)
    n_traj, n_exp, n_steps = x.shape[0], y.shape[0], x.shape[1]
    alpha = jnp.asarray(config.alpha, x.dtype)
    beta = jnp.asarray(config.effective_beta(x.shape[-1]), x.dtype)
    solver = _solver_key(config, method)
    chunk = default_chunk_size(config)
    n_pairs = n_traj * n_exp
    n_chunks = -(-n_pairs // chunk)
    pair = np.arange(n_chunks * chunk) % n_pairs  # the last chunk wraps around; dropped
    traj_idx = (pair // n_exp).astype(np.int32).reshape(n_chunks, chunk)
    exp_idx = (pair % n_exp).astype(np.int32).reshape(n_chunks, chunk)

    def solve(c: int) -> tuple[np.ndarray, ...]:
        with _precision(config):  # the x64 switch is per thread
            # A separate (cheap to compile) gather keeps the heavy stages specialised on
            # the chunk shape only, not on the numbers of trajectories and experts.
            chunk_arrays = _gather(x, x_mask, y, y_mask, traj_idx[c], exp_idx[c])
            cost, a, b = _chunk_problem(*chunk_arrays, config.cost, config.cosine_ridge)
            return jax.device_get(_chunk_rewards(cost, a, b, alpha, beta, solver))

    workers = min(default_workers(config), n_chunks)
    if workers > 1:
        with ThreadPoolExecutor(workers) as pool:
            parts = list(pool.map(solve, range(n_chunks)))
    else:
        parts = [solve(c) for c in range(n_chunks)]
    r = np.concatenate([p[0] for p in parts])[:n_pairs].reshape(n_traj, n_exp, n_steps)
    err = np.concatenate([p[1] for p in parts])[:n_pairs].reshape(n_traj, n_exp)
    n_abs = np.concatenate([p[2] for p in parts])[:n_pairs].reshape(n_traj, n_exp)
    if not np.all(np.isfinite(r)):
        raise InputError("non-finite rewards (observation magnitudes beyond the float range?)")
    best, winner, scores = jax.device_get(rewards.top1(r, np.asarray(x_mask)))
    return RewardOutput(
        np.asarray(best), np.asarray(winner, np.int64), np.asarray(scores), err, n_abs
    )


def pair_coupling(
    trajectory: np.ndarray,
    experts: Sequence[np.ndarray],
    expert: int,
    config: OTRConfig | None = None,
    trajectory_actions: np.ndarray | None = None,
    expert_actions: Sequence[np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The cost matrix [T, M] and the optimal coupling of one trajectory against expert
    `expert`, made as `label_dataset` makes them: the same atoms, standardisation over all
    the experts, cost and solver settings (for figures of one pair)."""
    config = config or OTRConfig()
    xs = atoms([trajectory], None if trajectory_actions is None else [trajectory_actions],
               config.use_actions, "trajectory")
    ys = atoms(experts, expert_actions, config.use_actions, "experts")
    check_same_dim(check_trajectories(xs, "trajectory"), check_trajectories(ys, "experts"),
                   "trajectory", "experts")
    x, x_mask = pad(xs, config.dtype, config.pad_multiple)
    y, y_mask = pad(ys, config.dtype, config.pad_multiple)
    with _precision(config):
        x, y = jnp.asarray(x, config.dtype), jnp.asarray(y, config.dtype)
        x_mask, y_mask = jnp.asarray(x_mask, bool), jnp.asarray(y_mask, bool)
        if config.standardize:
            x, y = standardize(x, x_mask, y, y_mask)
        one = slice(expert, expert + 1)
        cost, a, b = _chunk_problem(x, x_mask, y[one], y_mask[one], config.cost,
                                    config.cosine_ridge)
        problem = LinearProblem(cost, a, b, config.epsilon)
        out = Sinkhorn(config.iterations, config.tolerance, config.check_every,
                       config.absorb_threshold)(problem)
        plan = coupling(problem, out.f, out.g)
    n, m = len(trajectory), len(experts[expert])
    return np.asarray(cost[0, :n, :m]), np.asarray(plan[0, :n, :m])


@dataclasses.dataclass(frozen=True)
class TrajectoryLabels:
    """Unpadded result: rewards[i] has one reward per step of trajectory i."""

    rewards: list[np.ndarray]
    expert_index: np.ndarray
    scores: np.ndarray
    marginal_error: np.ndarray
    n_absorptions: np.ndarray


def compute_rewards(
    trajectories: Sequence[np.ndarray],
    experts: Sequence[np.ndarray],
    config: OTRConfig | None = None,
    trajectory_actions: Sequence[np.ndarray] | None = None,
    expert_actions: Sequence[np.ndarray] | None = None,
    method: str = "stabilized",
) -> TrajectoryLabels:
    """OTR rewards of each trajectory ([T_i, D] observation arrays) against the experts."""
    config = config or OTRConfig()
    xs = atoms(trajectories, trajectory_actions, config.use_actions, "trajectories")
    ys = atoms(experts, expert_actions, config.use_actions, "experts")
    dx = check_trajectories(xs, "trajectories")
    dy = check_trajectories(ys, "experts")
    check_same_dim(dx, dy, "trajectories", "experts")
    x, x_mask = pad(xs, config.dtype, config.pad_multiple)
    y, y_mask = pad(ys, config.dtype, config.pad_multiple)
    out = otr_rewards(x, x_mask, y, y_mask, config, method)
    lengths = x_mask.sum(axis=1)
    return TrajectoryLabels(
        rewards=[np.asarray(out.rewards[i, :n]) for i, n in enumerate(lengths)],
        expert_index=np.asarray(out.expert_index, np.int64),
        scores=np.asarray(out.scores),
        marginal_error=np.asarray(out.marginal_error),
        n_absorptions=np.asarray(out.n_absorptions),
    )


@dataclasses.dataclass(frozen=True)
class DatasetLabels:
    """Flat result: rewards [N] aligned with the dataset's transitions; per episode (in
    order of appearance) its id, winning expert index and scores [n_episodes, E]."""

    rewards: np.ndarray
    episode_index: np.ndarray
    expert_index: np.ndarray
    scores: np.ndarray
    details: TrajectoryLabels


def label_dataset(
    observations: np.ndarray,
    episode_ids: np.ndarray,
    expert_observations: np.ndarray,
    expert_episode_ids: np.ndarray,
    config: OTRConfig | None = None,
    actions: np.ndarray | None = None,
    expert_actions: np.ndarray | None = None,
) -> DatasetLabels:
    """Label flat D4RL-style arrays; rewards are never read, only observations (and actions
    if `config.use_actions`) and episode boundaries."""
    slices = validate({"observations": np.asarray(observations),
                       "episode_ids": np.asarray(episode_ids)}, "dataset")
    expert_slices = validate({"observations": np.asarray(expert_observations),
                              "episode_ids": np.asarray(expert_episode_ids)}, "experts")
    act = split(actions, slices) if actions is not None else None
    expert_act = split(expert_actions, expert_slices) if expert_actions is not None else None
    labels = compute_rewards(
        split(observations, slices),
        split(expert_observations, expert_slices),
        config,
        act,
        expert_act,
    )
    flat = np.concatenate(labels.rewards).astype(np.float32)
    ids = np.asarray(episode_ids)[[s.start for s in slices]].astype(np.int64)
    return DatasetLabels(flat, ids, labels.expert_index, labels.scores, labels)
