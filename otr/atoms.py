"""Atoms of the OT problems: per-trajectory arrays, padding and standardisation."""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from otr.validation import InputError

STD_FLOOR = 1e-6


def pad(
    trajs: Sequence[np.ndarray], dtype: str, multiple: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Stack [T_i, D] arrays into [B, L, D] (zero padded) and a [B, L] mask, where L is
    max T_i rounded up to a multiple of `multiple`."""
    n_max = -(-max(t.shape[0] for t in trajs) // multiple) * multiple
    out = np.zeros((len(trajs), n_max, trajs[0].shape[1]), dtype)
    mask = np.zeros((len(trajs), n_max), bool)
    for i, t in enumerate(trajs):
        out[i, : t.shape[0]] = t
        mask[i, : t.shape[0]] = True
    return out, mask


def atoms(
    observations: Sequence[np.ndarray],
    actions: Sequence[np.ndarray] | None,
    use_actions: bool,
    name: str,
) -> list[np.ndarray]:
    """Per-trajectory atoms: observations, or observations and actions side by side."""
    obs = [np.asarray(o) for o in observations]
    if not use_actions:
        return obs
    if actions is None:
        raise InputError(f"{name}: use_actions is set but no actions were given")
    acts = [np.asarray(a) for a in actions]
    if len(acts) != len(obs):
        raise InputError(f"{name}: {len(obs)} observation and {len(acts)} action trajectories")
    out = []
    for i, (o, a) in enumerate(zip(obs, acts, strict=True)):
        a = a.reshape(a.shape[0], -1) if a.ndim == 1 else a
        if a.shape[0] != o.shape[0]:
            raise InputError(f"{name}[{i}]: {o.shape[0]} observations but {a.shape[0]} actions")
        out.append(np.concatenate([o, a], axis=-1))
    return out


@jax.jit
def standardize(x: Array, x_mask: Array, y: Array, y_mask: Array) -> tuple[Array, Array]:
    """Standardise both sides with the per-dimension mean/std of the valid expert atoms."""
    w = y_mask[..., None].astype(y.dtype)
    count = jnp.maximum(jnp.sum(w, axis=(0, 1)), 1.0)
    mean = jnp.sum(y * w, axis=(0, 1)) / count
    var = jnp.sum(((y - mean) ** 2) * w, axis=(0, 1)) / count
    std = jnp.sqrt(var)
    std = jnp.where(std > STD_FLOOR, std, 1.0)
    xs = jnp.where(x_mask[..., None], (x - mean) / std, 0.0)
    ys = jnp.where(y_mask[..., None], (y - mean) / std, 0.0)
    return xs, ys
