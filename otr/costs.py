"""Pairwise ground costs between two point clouds (batched over leading axes)."""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

COSINE_MAX = 2.0


def cosine(x: Array, y: Array, ridge: float = 1e-8) -> Array:
    """Cosine distance 1 - <x,y> / (|x||y| + ridge), clipped to [0, 2].

    x: [..., n, d], y: [..., m, d] -> [..., n, m]. One batched GEMM plus an outer product
    of the norms. A zero-norm atom has <x,y> = 0, hence cost exactly 1 against every atom
    (the reference's behaviour), and never a NaN.
    """
    dots = jnp.einsum("...nd,...md->...nm", x, y)
    nx = jnp.linalg.norm(x, axis=-1)
    ny = jnp.linalg.norm(y, axis=-1)
    denom = nx[..., :, None] * ny[..., None, :] + jnp.asarray(ridge, x.dtype)
    return jnp.clip(1.0 - dots / denom, 0.0, COSINE_MAX)


def sqeuclidean(x: Array, y: Array) -> Array:
    """Squared Euclidean distance |x - y|^2 (clipped at 0), x: [..., n, d], y: [..., m, d]."""
    dots = jnp.einsum("...nd,...md->...nm", x, y)
    sx = jnp.sum(x * x, axis=-1)
    sy = jnp.sum(y * y, axis=-1)
    return jnp.maximum(sx[..., :, None] + sy[..., None, :] - 2.0 * dots, 0.0)


def pairwise(x: Array, y: Array, name: str = "cosine", ridge: float = 1e-8) -> Array:
    """Cost matrix by name ("cosine" or "sqeuclidean")."""
    if name == "cosine":
        return cosine(x, y, ridge)
    if name == "sqeuclidean":
        return sqeuclidean(x, y)
    raise ValueError(f"unknown cost {name!r}")
