"""Network shapes, initialisation and the deterministic action."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from iql import networks as nets


def test_shapes_and_orthogonal_init():
    key = jax.random.PRNGKey(0)
    critic = nets.init_critic(key, 15, 3, (32, 32), math.sqrt(2))
    value = nets.init_value(key, 15, (32, 32), math.sqrt(2))
    actor = nets.init_actor(key, 15, 3, (32, 32), math.sqrt(2))
    obs, act = jnp.ones((7, 15)), jnp.zeros((7, 3))
    assert nets.critic(critic, obs, act).shape == (2, 7)
    assert nets.value(value, obs).shape == (7,)
    assert nets.actor_mean(actor, obs).shape == (7, 3)
    w = value["w"][1]  # square hidden kernel: W^T W = gain^2 I
    np.testing.assert_allclose(w.T @ w, 2.0 * np.eye(32), atol=1e-5)
    assert all(float(jnp.abs(b).max()) == 0.0 for b in value["b"])
    np.testing.assert_array_equal(actor["log_std"], 0.0)
    # the two critics are initialised independently
    assert not np.allclose(critic["w"][1][0], critic["w"][1][1])


def test_twin_mlp_matches_two_separate_mlps():
    key = jax.random.PRNGKey(1)
    critic = nets.init_critic(key, 4, 2, (8, 8), 1.0)
    x = jax.random.normal(key, (5, 6))
    twin = nets.twin_mlp(critic, x)
    for i in range(2):
        single = jax.tree_util.tree_map(lambda a, i=i: a[i], critic)
        np.testing.assert_allclose(twin[i], nets.mlp(single, x), rtol=1e-5, atol=1e-6)


def test_deterministic_action_in_bounds_and_log_std_clip():
    key = jax.random.PRNGKey(2)
    actor = nets.init_actor(key, 15, 3, (16,), 10.0)
    a = nets.deterministic_action(actor, 100.0 * jax.random.normal(key, (50, 15)))
    assert float(jnp.abs(a).max()) <= 1.0
    actor["log_std"] = jnp.array([-9.0, 0.5, 7.0])
    np.testing.assert_allclose(nets.actor_log_std(actor, -5.0, 2.0), [-5.0, 0.5, 2.0])


def test_critic_clips_actions_to_bounds():
    critic = nets.init_critic(jax.random.PRNGKey(3), 2, 1, (8,), 1.0)
    obs = jnp.ones((1, 2))
    np.testing.assert_allclose(nets.critic(critic, obs, jnp.array([[5.0]])),
                               nets.critic(critic, obs, jnp.array([[1.0]])))
