"""IQL loss terms as pure functions of arrays; every per-sample array is [B]."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp


def _check_1d(*arrays: jax.Array) -> None:
    shape = arrays[0].shape
    for a in arrays:
        if a.ndim != 1 or a.shape != shape:
            raise ValueError(f"expected matching [B] arrays, got {[x.shape for x in arrays]}")


def expectile_loss(diff: jax.Array, expectile: float) -> jax.Array:
    """mean(|expectile - 1[diff < 0]| * diff^2) with diff = target - prediction, [B] -> []."""
    _check_1d(diff)
    weight = jnp.where(diff > 0, expectile, 1.0 - expectile)
    return jnp.mean(weight * jnp.square(diff))


def awr_weights(adv: jax.Array, temperature: float, max_weight: float) -> jax.Array:
    """Detached advantage weights min(exp(temperature * adv), max_weight), [B] -> [B]."""
    _check_1d(adv)
    return jax.lax.stop_gradient(jnp.minimum(jnp.exp(temperature * adv), max_weight))


def gaussian_log_prob(mean: jax.Array, log_std: jax.Array, actions: jax.Array) -> jax.Array:
    """Diagonal Normal log-density summed over the action axis, [B, A] -> [B]."""
    if mean.shape != actions.shape or log_std.shape != actions.shape[-1:]:
        raise ValueError(f"shapes mean {mean.shape}, log_std {log_std.shape}, a {actions.shape}")
    z = (actions - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * jnp.square(z) - log_std - 0.5 * math.log(2.0 * math.pi), axis=-1)


def value_loss(v: jax.Array, target_q_min: jax.Array, expectile: float) -> jax.Array:
    """Expectile regression of V(s) onto min target Q(s, a)."""
    _check_1d(v, target_q_min)
    return expectile_loss(target_q_min - v, expectile)


def td_target(rewards: jax.Array, masks: jax.Array, next_v: jax.Array,
              discount: float) -> jax.Array:
    """r + discount * (1 - terminal) * V(s'), no gradient, [B]."""
    _check_1d(rewards, masks, next_v)
    return jax.lax.stop_gradient(rewards + discount * masks * next_v)


def critic_loss(q: jax.Array, target: jax.Array) -> jax.Array:
    """Sum over the twin critics of the mean squared TD error; q [2, B], target [B]."""
    _check_1d(target)
    if q.ndim != 2 or q.shape[1:] != target.shape:
        raise ValueError(f"q must be [n_critics, B] with B={target.shape[0]}, got {q.shape}")
    return jnp.sum(jnp.mean(jnp.square(q - target[None, :]), axis=1))


def actor_loss(log_prob: jax.Array, weights: jax.Array) -> jax.Array:
    """Advantage-weighted regression: -mean(weights * log pi(a|s))."""
    _check_1d(log_prob, weights)
    return -jnp.mean(weights * log_prob)


def polyak(target: jax.Array, online: jax.Array, tau: float) -> jax.Array:
    """(1 - tau) * target + tau * online."""
    return target + tau * (online - target)
