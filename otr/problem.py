"""Entropic OT problem: a cost matrix, epsilon and two (possibly padded) marginals."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jax import Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LinearProblem:
    """Batched balanced entropic OT problem.

    cost: [B, n, m]; a: [B, n] and b: [B, m] non-negative weights, zero on padded atoms,
    each summing to 1 over the valid atoms; epsilon: absolute regularisation (static).
    """

    cost: Array
    a: Array
    b: Array
    epsilon: float = dataclasses.field(default=0.01, metadata={"static": True})

    @property
    def row_mask(self) -> Array:
        return self.a > 0

    @property
    def col_mask(self) -> Array:
        return self.b > 0

    @property
    def mask(self) -> Array:
        return self.row_mask[..., :, None] & self.col_mask[..., None, :]


def uniform_weights(mask: Array, dtype: jnp.dtype) -> Array:
    """Uniform weights 1/n_valid on the valid entries of `mask` [..., n], 0 elsewhere."""
    count = jnp.sum(mask, axis=-1, keepdims=True)
    return jnp.where(mask, 1.0 / jnp.maximum(count, 1), 0.0).astype(dtype)


def make_problem(cost: Array, row_mask: Array, col_mask: Array, epsilon: float) -> LinearProblem:
    """Problem with uniform marginals over the valid rows and columns."""
    return LinearProblem(
        cost=cost,
        a=uniform_weights(row_mask, cost.dtype),
        b=uniform_weights(col_mask, cost.dtype),
        epsilon=epsilon,
    )
