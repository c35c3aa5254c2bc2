"""IQL loss terms against hand-computed numbers."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import norm

from iql import losses


def test_expectile_loss_is_asymmetric():
    diff = jnp.array([2.0, -1.0])  # target - prediction
    # weights 0.7 for the positive residual, 0.3 for the negative one
    assert float(losses.expectile_loss(diff, 0.7)) == pytest.approx((0.7 * 4 + 0.3 * 1) / 2)
    assert float(losses.expectile_loss(-diff, 0.7)) == pytest.approx((0.3 * 4 + 0.7 * 1) / 2)


def test_expectile_half_is_half_mse():
    diff = jnp.array([0.5, -1.5, 3.0, 0.0])
    assert float(losses.expectile_loss(diff, 0.5)) == pytest.approx(
        0.5 * float(jnp.mean(diff**2)), rel=1e-6)


def test_value_loss_regresses_onto_target_minus_v():
    v = jnp.array([1.0, 1.0])
    q = jnp.array([3.0, 0.0])  # residuals +2 and -1
    assert float(losses.value_loss(v, q, 0.9)) == pytest.approx((0.9 * 4 + 0.1 * 1) / 2)


def test_awr_weights_are_clipped_and_detached():
    adv = jnp.array([0.0, 1.0, -1.0, 10.0, 1000.0])
    w = losses.awr_weights(adv, 3.0, 100.0)
    np.testing.assert_allclose(w, [1.0, math.exp(3.0), math.exp(-3.0), 100.0, 100.0], rtol=1e-6)
    grad = jax.grad(lambda a: jnp.sum(losses.awr_weights(a, 3.0, 100.0)))(adv)
    np.testing.assert_array_equal(grad, 0.0)


def test_gaussian_log_prob_matches_scipy():
    mean = jnp.array([[0.1, -0.2, 0.3], [0.0, 0.0, 0.0]])
    log_std = jnp.array([-0.5, 0.0, 0.7])
    act = jnp.array([[0.5, 0.5, -0.5], [1.0, -1.0, 0.0]])
    ref = norm.logpdf(np.asarray(act), np.asarray(mean), np.exp(np.asarray(log_std))).sum(-1)
    np.testing.assert_allclose(losses.gaussian_log_prob(mean, log_std, act), ref, rtol=1e-5)


def test_critic_loss_sums_the_twins():
    q = jnp.array([[1.0, 2.0], [3.0, 4.0]])
    target = jnp.array([1.0, 1.0])
    # mean((0, 1)^2) + mean((2, 3)^2) = 0.5 + 6.5
    assert float(losses.critic_loss(q, target)) == pytest.approx(7.0)


def test_td_target_stops_at_terminals_only():
    r = jnp.array([1.0, 1.0])
    masks = jnp.array([1.0, 0.0])  # second transition is terminal
    v_next = jnp.array([10.0, 10.0])
    np.testing.assert_allclose(losses.td_target(r, masks, v_next, 0.99), [1.0 + 9.9, 1.0])


def test_actor_loss_is_weighted_negative_log_likelihood():
    logp = jnp.array([-1.0, -2.0])
    w = jnp.array([1.0, 3.0])
    assert float(losses.actor_loss(logp, w)) == pytest.approx((1.0 + 6.0) / 2)


def test_polyak_moves_by_tau():
    t, o = jnp.array([1.0, -2.0]), jnp.array([3.0, 2.0])
    np.testing.assert_allclose(losses.polyak(t, o, 0.005), [1.01, -1.98], rtol=1e-6)


@pytest.mark.parametrize("bad", [
    lambda: losses.value_loss(jnp.zeros((4, 1)), jnp.zeros(4), 0.7),
    lambda: losses.td_target(jnp.zeros(4), jnp.zeros((4, 1)), jnp.zeros(4), 0.99),
    lambda: losses.critic_loss(jnp.zeros((2, 4, 1)), jnp.zeros(4)),
    lambda: losses.actor_loss(jnp.zeros(4), jnp.zeros((4, 1))),
    lambda: losses.gaussian_log_prob(jnp.zeros((4, 3)), jnp.zeros(3), jnp.zeros((4, 1))),
])
def test_no_silent_broadcasts(bad):
    with pytest.raises(ValueError):
        bad()
