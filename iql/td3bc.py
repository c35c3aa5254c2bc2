"""TD3+BC (Fujimoto & Gu 2021): TD3's twin critics and delayed deterministic actor, the
actor's loss a behaviour-cloning term plus Q scaled by alpha / mean |Q|. Pure functions of
one seed, vectorised over seeds by iql.learner's training call, like IQL.

Observations are standardised by the data set's mean and std (the paper's state
normalisation), computed from the data each training call and kept in the state; the policy
the lifecycle evaluates and records has that standardisation folded into its first layer,
so it is an ordinary actor of iql.networks.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from infra.learner import Policy
from iql import losses
from iql import networks as nets
from iql.config import TD3BCConfig
from iql.learner import (
    ActorLearner,
    Batch,
    Setup,
    actor_policy,
    apply_updates,
    cached_train_fn,
    jitted_init,
    scan_updates,
    stack_seeds,
)

STD_FLOOR = 1e-3  # the paper's epsilon under the state std


class TD3BCState(NamedTuple):
    """Everything one seed needs to continue training exactly."""

    actor: nets.Params  # an iql.networks actor; its log-std is unused
    actor_opt: optax.OptState
    target_actor: nets.Params
    critic: nets.Params
    critic_opt: optax.OptState
    target_critic: nets.Params
    obs_mean: jax.Array  # [D] the standardisation the networks see (0 and 1: none)
    obs_std: jax.Array  # [D]
    rng: jax.Array  # raw uint32 PRNG key [2]
    step: jax.Array  # int32 []


def optimizers(cfg: TD3BCConfig) -> tuple[optax.GradientTransformation, ...]:
    """(actor, critic) Adam at constant rates."""
    return optax.adam(cfg.actor_lr), optax.adam(cfg.critic_lr)


def init_state(setup: Setup, seed: int | jax.Array, obs_dim: int, act_dim: int) -> TD3BCState:
    """Initial state of one seed; depends only on `seed`."""
    cfg: TD3BCConfig = setup.hp
    key, k_actor, k_critic = jax.random.split(jax.random.PRNGKey(seed), 3)
    actor = nets.init_actor(k_actor, obs_dim, act_dim, cfg.hidden_dims, cfg.init_gain)
    critic = nets.init_critic(k_critic, obs_dim, act_dim, cfg.hidden_dims, cfg.init_gain)
    actor_tx, critic_tx = optimizers(cfg)
    copy = partial(jax.tree_util.tree_map, jnp.copy)
    return TD3BCState(actor, actor_tx.init(actor), copy(actor), critic, critic_tx.init(critic),
                      copy(critic), jnp.zeros((obs_dim,), jnp.float32),
                      jnp.ones((obs_dim,), jnp.float32), key, jnp.zeros((), jnp.int32))


def standardisation(cfg: TD3BCConfig, observations: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(mean, std) the networks standardise observations by: the data set's, or (0, 1)."""
    d = observations.shape[-1]
    if not cfg.normalize_states:
        return jnp.zeros((d,), jnp.float32), jnp.ones((d,), jnp.float32)
    return jnp.mean(observations, axis=0), jnp.std(observations, axis=0) + STD_FLOOR


def update(setup: Setup, state: TD3BCState, batch: Batch) -> tuple[TD3BCState, dict]:
    """One TD3+BC step of one seed: the critics every step; the actor and both targets every
    `policy_freq`-th step."""
    cfg: TD3BCConfig = setup.hp
    actor_tx, critic_tx = optimizers(cfg)
    obs = (batch.observations - state.obs_mean) / state.obs_std
    next_obs = (batch.next_observations - state.obs_mean) / state.obs_std
    rng, k_noise = jax.random.split(state.rng)

    noise = jnp.clip(cfg.policy_noise * jax.random.normal(k_noise, batch.actions.shape),
                     -cfg.noise_clip, cfg.noise_clip)
    next_act = jnp.clip(nets.actor_mean(state.target_actor, next_obs) + noise, -1.0, 1.0)
    next_q = jnp.min(nets.critic(state.target_critic, next_obs, next_act), axis=0)
    target = losses.td_target(batch.rewards, batch.masks, next_q, cfg.discount)
    q_loss, q_grads = jax.value_and_grad(
        lambda cp: losses.critic_loss(nets.critic(cp, obs, batch.actions), target))(state.critic)
    critic, critic_opt = apply_updates(critic_tx, q_grads, state.critic_opt, state.critic)

    def actor_loss(ap: nets.Params) -> jax.Array:
        pi = nets.actor_mean(ap, obs)
        q = nets.critic(critic, obs, pi)[0]
        scale = cfg.alpha / jax.lax.stop_gradient(jnp.mean(jnp.abs(q)))
        return -scale * jnp.mean(q) + jnp.mean(jnp.square(pi - batch.actions))

    def delayed(_: None) -> tuple:
        loss, grads = jax.value_and_grad(actor_loss)(state.actor)
        actor, actor_opt = apply_updates(actor_tx, grads, state.actor_opt, state.actor)
        polyak = partial(jax.tree_util.tree_map, lambda t, o: losses.polyak(t, o, cfg.tau))
        return (actor, actor_opt, polyak(state.target_actor, actor),
                polyak(state.target_critic, critic), loss)

    def held(_: None) -> tuple:
        return (state.actor, state.actor_opt, state.target_actor, state.target_critic,
                actor_loss(state.actor))

    actor, actor_opt, target_actor, target_critic, a_loss = jax.lax.cond(
        (state.step + 1) % cfg.policy_freq == 0, delayed, held, None)
    new = TD3BCState(actor, actor_opt, target_actor, critic, critic_opt, target_critic,
                     state.obs_mean, state.obs_std, rng, state.step + 1)
    return new, {"q_loss": q_loss, "actor_loss": a_loss, "q_mean": jnp.mean(target)}


def train_steps(setup: Setup, state: TD3BCState, data: Batch,
                n_updates: int) -> tuple[TD3BCState, dict]:
    """`n_updates` TD3+BC updates of one seed, standardising by the data set it trains on."""
    mean, std = standardisation(setup.hp, data.observations)
    state = state._replace(obs_mean=mean, obs_std=std)
    return scan_updates(partial(update, setup), setup.hp.batch_size, state, data, n_updates)


def folded_actor(state: TD3BCState) -> nets.Params:
    """The actor (seeds on the leading axis) acting on raw observations: the standardisation
    folded into its first layer (W' = W / std, b' = b - (mean / std) W)."""
    mean = state.actor["mean"]
    w0, b0 = mean["w"][0], mean["b"][0]  # [S, D, H], [S, H]
    scaled = w0 / state.obs_std[..., :, None]
    shift = jnp.einsum("sd,sdh->sh", state.obs_mean / state.obs_std, w0)
    layers = {"w": [scaled, *mean["w"][1:]], "b": [b0 - shift, *mean["b"][1:]]}
    return {"mean": layers, "log_std": state.actor["log_std"]}


def make_train_fn(setup: Setup):
    """Jitted seed-vectorised TD3+BC training call."""
    return cached_train_fn(train_steps, setup)


class TD3BCLearner(ActorLearner):
    """TD3+BC under the infra.learner.OfflineLearner interface."""

    name = "td3bc"

    def init(self, seeds: Sequence[int], obs_dim: int, act_dim: int) -> TD3BCState:
        return stack_seeds(jitted_init(init_state, self.setup, obs_dim, act_dim), seeds)

    def train(self, state: TD3BCState, data: Batch,
              n_updates: int) -> tuple[TD3BCState, dict]:
        return make_train_fn(self.setup)(state, data, n_updates)

    def policy(self, state: TD3BCState) -> Policy:
        return actor_policy(self.setup, folded_actor(state))

    def policy_params(self, state: TD3BCState) -> nets.Params:
        return jax.device_get(folded_actor(state))
