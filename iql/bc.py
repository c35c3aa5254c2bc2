"""Behaviour cloning: IQL's Gaussian actor fitted to the data set's actions with unit weights
(its own state and update; no value or critic networks)."""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache, partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from iql import networks as nets
from iql.learner import (
    ActorLearner,
    Batch,
    Setup,
    actor_step,
    scan_updates,
    stack_seeds,
    vmapped_train_fn,
)


class BCState(NamedTuple):
    """Everything one seed needs to continue training exactly."""

    actor: nets.Params
    actor_opt: optax.OptState
    rng: jax.Array  # raw uint32 PRNG key [2]
    step: jax.Array  # int32 []


def optimizer(setup: Setup) -> optax.GradientTransformation:
    """Adam with the actor's rate cosine-decayed to 0 over the run's steps (as IQL's actor)."""
    return optax.adam(optax.cosine_decay_schedule(setup.hp.actor_lr, decay_steps=setup.steps))


def init_state(setup: Setup, seed: int | jax.Array, obs_dim: int, act_dim: int) -> BCState:
    """Initial state of one seed: the actor and PRNG key IQL would start from for `seed`."""
    cfg = setup.hp
    key = jax.random.PRNGKey(seed)
    key, k_actor, _, _ = jax.random.split(key, 4)  # IQL's split: the same actor and stream
    actor = nets.init_actor(k_actor, obs_dim, act_dim, cfg.hidden_dims, cfg.init_gain)
    return BCState(actor, optimizer(setup).init(actor), key, jnp.zeros((), jnp.int32))


def update(setup: Setup, state: BCState, batch: Batch) -> tuple[BCState, dict]:
    """One behaviour-cloning step of one seed (rewards, masks and next states are unused)."""
    weights = jnp.ones((batch.observations.shape[0],), jnp.float32)
    actor, actor_opt, loss = actor_step(setup, optimizer(setup), state.actor, state.actor_opt,
                                        batch.observations, batch.actions, weights)
    return BCState(actor, actor_opt, state.rng, state.step + 1), {"actor_loss": loss}


def train_steps(setup: Setup, state: BCState, data: Batch,
                n_updates: int) -> tuple[BCState, dict]:
    return scan_updates(partial(update, setup), setup.hp.batch_size, state, data, n_updates)


@lru_cache(maxsize=32)
def _jitted_init(setup: Setup, obs_dim: int, act_dim: int):
    return jax.jit(partial(init_state, setup, obs_dim=obs_dim, act_dim=act_dim),
                   compiler_options=setup.compiler_options())


@lru_cache(maxsize=32)
def make_train_fn(setup: Setup):
    return vmapped_train_fn(train_steps, setup)


@lru_cache(maxsize=32)
def make_update_fn(setup: Setup):
    """Jitted single-seed `update` (for inspection and tests)."""
    return jax.jit(partial(update, setup), compiler_options=setup.compiler_options())


class BCLearner(ActorLearner):
    """Behaviour cloning under the infra.learner.OfflineLearner interface."""

    name = "bc"

    def init(self, seeds: Sequence[int], obs_dim: int, act_dim: int) -> BCState:
        return stack_seeds(_jitted_init(self.setup, obs_dim, act_dim), seeds)

    def train(self, state: BCState, data: Batch, n_updates: int) -> tuple[BCState, dict]:
        return make_train_fn(self.setup)(state, data, n_updates)
