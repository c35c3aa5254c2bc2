"""Hand-written MLPs: twin Q, value V and Gaussian actor with tanh mean (pure functions)."""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp

Params = dict


def init_mlp(key: jax.Array, sizes: Sequence[int], gain: float) -> Params:
    """MLP parameters: orthogonal(gain) kernels [in, out], zero biases."""
    init = jax.nn.initializers.orthogonal(scale=gain)
    keys = jax.random.split(key, len(sizes) - 1)
    shapes = list(zip(sizes[:-1], sizes[1:], strict=True))
    return {
        "w": [init(k, s, jnp.float32) for k, s in zip(keys, shapes, strict=True)],
        "b": [jnp.zeros((o,), jnp.float32) for _, o in shapes],
    }


def mlp(params: Params, x: jax.Array) -> jax.Array:
    """ReLU MLP with a linear output layer; x [..., in] -> [..., out]."""
    n = len(params["w"])
    for i, (w, b) in enumerate(zip(params["w"], params["b"], strict=True)):
        x = x @ w + b
        if i < n - 1:
            x = jax.nn.relu(x)
    return x


def twin_mlp(params: Params, x: jax.Array) -> jax.Array:
    """Two stacked MLPs (leading axis 2 on every leaf) on the same input: x [B, in] -> [2, B, out].

    The first layer is one [B, in] x [in, 2*H] matmul; later layers are batched over the twin axis.
    """
    n = len(params["w"])
    w0, b0 = params["w"][0], params["b"][0]  # [2, in, H], [2, H]
    h = jnp.einsum("bi,eih->ebh", x, w0) + b0[:, None, :]
    for i in range(1, n):
        h = jax.nn.relu(h)
        h = jnp.einsum("ebi,eio->ebo", h, params["w"][i]) + params["b"][i][:, None, :]
    return h


def init_critic(key: jax.Array, obs_dim: int, act_dim: int, hidden: Sequence[int],
                gain: float) -> Params:
    """Twin Q parameters, every leaf stacked on a leading axis of size 2."""
    k1, k2 = jax.random.split(key)
    sizes = (obs_dim + act_dim, *hidden, 1)
    q1, q2 = init_mlp(k1, sizes, gain), init_mlp(k2, sizes, gain)
    return jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), q1, q2)


def critic(params: Params, obs: jax.Array, act: jax.Array) -> jax.Array:
    """Twin Q values, [B, D] x [B, A] -> [2, B]."""
    act = jnp.clip(act, -1.0, 1.0)
    q = twin_mlp(params, jnp.concatenate([obs, act], axis=-1))
    return q[..., 0]


def init_value(key: jax.Array, obs_dim: int, hidden: Sequence[int], gain: float) -> Params:
    return init_mlp(key, (obs_dim, *hidden, 1), gain)


def value(params: Params, obs: jax.Array) -> jax.Array:
    """State value, [B, D] -> [B]."""
    return mlp(params, obs)[..., 0]


def init_actor(key: jax.Array, obs_dim: int, act_dim: int, hidden: Sequence[int],
               gain: float) -> Params:
    """Gaussian actor: MLP for the mean and a state-independent log-std vector (init 0)."""
    return {
        "mean": init_mlp(key, (obs_dim, *hidden, act_dim), gain),
        "log_std": jnp.zeros((act_dim,), jnp.float32),
    }


def actor_mean(params: Params, obs: jax.Array) -> jax.Array:
    """Mean action tanh(mu(s)), [B, D] -> [B, A]."""
    return jnp.tanh(mlp(params["mean"], obs))


def actor_log_std(params: Params, log_std_min: float, log_std_max: float) -> jax.Array:
    return jnp.clip(params["log_std"], log_std_min, log_std_max)


def deterministic_action(params: Params, obs: jax.Array) -> jax.Array:
    """Evaluation action clip(tanh(mu(s)), -1, 1)."""
    return jnp.clip(actor_mean(params, obs), -1.0, 1.0)
