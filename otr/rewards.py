"""From per-step OT costs to squashed rewards, and top-1 aggregation over experts."""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array


def squash(row_cost: Array, mask: Array, alpha: float, beta: float) -> Array:
    """r_t = alpha * exp(-beta * c_t) on valid steps, 0 on padding."""
    return jnp.where(mask, alpha * jnp.exp(-beta * row_cost), 0.0)


def top1(rewards: Array, mask: Array) -> tuple[Array, Array, Array]:
    """Keep, per trajectory, the rewards of the expert with the highest summed reward.

    rewards: [B, E, N]; mask: [B, N]. Returns (rewards [B, N], winner [B], scores [B, E]).
    Ties go to the lowest expert index.
    """
    scores = jnp.sum(jnp.where(mask[:, None, :], rewards, 0.0), axis=-1)
    winner = jnp.argmax(scores, axis=-1)
    best = jnp.take_along_axis(rewards, winner[:, None, None], axis=1)[:, 0, :]
    return best, winner, scores
