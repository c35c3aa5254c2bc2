"""Pure-functional IQL learner (official update order: V, actor, Q, Polyak) and its
seed-vectorised, scan-fused training call."""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache, partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from iql import losses
from iql import networks as nets
from iql.config import IQLConfig


class Batch(NamedTuple):
    """Transitions; leading axis N (dataset) or B (minibatch)."""

    observations: jax.Array  # [., D] float32
    actions: jax.Array  # [., A] float32
    rewards: jax.Array  # [.] float32, already rescaled
    masks: jax.Array  # [.] float32, 1 - terminal
    next_observations: jax.Array  # [., D] float32


class TrainState(NamedTuple):
    """Everything one seed needs to continue training exactly."""

    actor: nets.Params
    actor_opt: optax.OptState
    value: nets.Params
    value_opt: optax.OptState
    critic: nets.Params
    critic_opt: optax.OptState
    target_critic: nets.Params
    rng: jax.Array  # raw uint32 PRNG key [2]
    step: jax.Array  # int32 []


def optimizers(cfg: IQLConfig) -> tuple[optax.GradientTransformation, ...]:
    """(actor, value, critic) Adam optimisers; the actor's rate is cosine-decayed to 0."""
    actor_lr = optax.cosine_decay_schedule(cfg.actor_lr, decay_steps=cfg.steps)
    return optax.adam(actor_lr), optax.adam(cfg.value_lr), optax.adam(cfg.critic_lr)


def init_state(cfg: IQLConfig, seed: int | jax.Array, obs_dim: int, act_dim: int) -> TrainState:
    """Initial state of one seed; depends only on `seed`."""
    key = jax.random.PRNGKey(seed)
    key, k_actor, k_value, k_critic = jax.random.split(key, 4)
    actor = nets.init_actor(k_actor, obs_dim, act_dim, cfg.hidden_dims, cfg.init_gain)
    value = nets.init_value(k_value, obs_dim, cfg.hidden_dims, cfg.init_gain)
    critic = nets.init_critic(k_critic, obs_dim, act_dim, cfg.hidden_dims, cfg.init_gain)
    actor_tx, value_tx, critic_tx = optimizers(cfg)
    return TrainState(
        actor=actor,
        actor_opt=actor_tx.init(actor),
        value=value,
        value_opt=value_tx.init(value),
        critic=critic,
        critic_opt=critic_tx.init(critic),
        target_critic=jax.tree_util.tree_map(jnp.copy, critic),
        rng=key,
        step=jnp.zeros((), jnp.int32),
    )


def init_states(cfg: IQLConfig, seeds: list[int], obs_dim: int, act_dim: int) -> TrainState:
    """States of several seeds stacked on a leading axis (each seed initialised on its own:
    one jit of the vmapped initialiser hung XLA:CPU with jax 0.10.2 on this machine)."""
    init = _jitted_init(cfg, obs_dim, act_dim)
    states = [jax.device_get(init(jnp.int32(s))) for s in seeds]
    return jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs)), *states)


@lru_cache(maxsize=32)
def _jitted_init(cfg: IQLConfig, obs_dim: int, act_dim: int):
    return jax.jit(partial(init_state, cfg, obs_dim=obs_dim, act_dim=act_dim),
                   compiler_options=cfg.compiler_options())


def sample_batch(data: Batch, key: jax.Array, batch_size: int) -> Batch:
    """Uniform minibatch (with replacement) drawn on device."""
    n = data.rewards.shape[0]
    idx = jax.random.randint(key, (batch_size,), 0, n)
    return jax.tree_util.tree_map(lambda x: x[idx], data)


def _apply(tx: optax.GradientTransformation, grads, opt_state, params):
    updates, opt_state = tx.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state


def update(cfg: IQLConfig, state: TrainState, batch: Batch) -> tuple[TrainState, dict]:
    """One IQL gradient step of one seed."""
    actor_tx, value_tx, critic_tx = optimizers(cfg)
    obs, act = batch.observations, batch.actions
    b = obs.shape[0]
    bc = cfg.variant == "bc"
    metrics = {}

    if not bc:
        # 1) V: expectile regression onto the min of the *target* twin Q.
        target_q = jnp.min(nets.critic(state.target_critic, obs, act), axis=0)  # [B]

        def v_loss_fn(vp):
            return losses.value_loss(nets.value(vp, obs), target_q, cfg.expectile)

        v_loss, v_grads = jax.value_and_grad(v_loss_fn)(state.value)
        value, value_opt = _apply(value_tx, v_grads, state.value_opt, state.value)
        # the updated V at s (advantage) and s' (TD target) in one forward pass
        v_both = nets.value(value, jnp.concatenate([obs, batch.next_observations], axis=0))
        v_new, next_v = v_both[:b], v_both[b:]
        adv = target_q - v_new
        weights = losses.awr_weights(adv, cfg.temperature, cfg.max_weight)
        metrics.update(v_loss=v_loss, adv_mean=jnp.mean(adv), weight_mean=jnp.mean(weights))
    else:
        value, value_opt = state.value, state.value_opt
        weights = jnp.ones((b,), jnp.float32)

    # 2) actor: advantage-weighted log-likelihood of the dataset actions.
    def a_loss_fn(ap):
        mean = nets.actor_mean(ap, obs)
        log_std = nets.actor_log_std(ap, cfg.log_std_min, cfg.log_std_max)
        return losses.actor_loss(losses.gaussian_log_prob(mean, log_std, act), weights)

    a_loss, a_grads = jax.value_and_grad(a_loss_fn)(state.actor)
    actor, actor_opt = _apply(actor_tx, a_grads, state.actor_opt, state.actor)
    metrics["actor_loss"] = a_loss

    if not bc:
        # 3) twin Q onto r + gamma * (1 - terminal) * V_new(s').
        target = losses.td_target(batch.rewards, batch.masks, next_v, cfg.discount)

        def q_loss_fn(cp):
            return losses.critic_loss(nets.critic(cp, obs, act), target)

        q_loss, q_grads = jax.value_and_grad(q_loss_fn)(state.critic)
        critic, critic_opt = _apply(critic_tx, q_grads, state.critic_opt, state.critic)
        # 4) Polyak update of the target twin Q.
        target_critic = jax.tree_util.tree_map(
            lambda t, o: losses.polyak(t, o, cfg.tau), state.target_critic, critic)
        metrics["q_loss"] = q_loss
    else:
        critic, critic_opt, target_critic = state.critic, state.critic_opt, state.target_critic

    new_state = TrainState(actor, actor_opt, value, value_opt, critic, critic_opt,
                           target_critic, state.rng, state.step + 1)
    return new_state, metrics


def train_steps(cfg: IQLConfig, state: TrainState, data: Batch,
                n_updates: int) -> tuple[TrainState, dict]:
    """`n_updates` sampled updates of one seed in a lax.scan; metrics are chunk means."""

    def body(st: TrainState, _):
        rng, key = jax.random.split(st.rng)
        st = st._replace(rng=rng)
        return update(cfg, st, sample_batch(data, key, cfg.batch_size))

    state, metrics = jax.lax.scan(body, state, None, length=n_updates)
    return state, jax.tree_util.tree_map(jnp.mean, metrics)


@lru_cache(maxsize=32)
def make_train_fn(cfg: IQLConfig) -> Callable[[TrainState, Batch, int], tuple[TrainState, dict]]:
    """Jitted (states[S], data, n_updates) -> (states, metrics[S]); seeds are vmapped, the data
    set is shared, state buffers are donated. Nothing couples the seeds."""

    def fn(states: TrainState, data: Batch, n_updates: int):
        one = partial(train_steps, cfg, data=data, n_updates=n_updates)
        return jax.vmap(one)(states)

    return jax.jit(fn, static_argnums=2, donate_argnums=0,
                   compiler_options=cfg.compiler_options())


@lru_cache(maxsize=32)
def make_policy_fn(cfg: IQLConfig) -> Callable[[nets.Params, jax.Array], jax.Array]:
    """Jitted deterministic policy over seeds: (actor params[S], obs [S, E, D]) -> [S, E, A]."""
    return jax.jit(jax.vmap(nets.deterministic_action), compiler_options=cfg.compiler_options())


@lru_cache(maxsize=32)
def make_update_fn(cfg: IQLConfig) -> Callable[[TrainState, Batch], tuple[TrainState, dict]]:
    """Jitted single-seed `update` (for inspection and tests)."""
    return jax.jit(partial(update, cfg), compiler_options=cfg.compiler_options())
