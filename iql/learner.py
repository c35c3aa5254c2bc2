"""Pure-functional IQL learner (official update order: V, actor, Q, Polyak), its
seed-vectorised, scan-fused training call, and `IQLLearner`, its infra.learner interface."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache, partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from infra.learner import Policy, Transitions
from infra.machine import one_blas_thread
from iql import losses
from iql import networks as nets
from iql.config import IQLConfig

Batch = Transitions  # transitions; leading axis N (data set) or B (minibatch)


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


@dataclass(frozen=True)
class Setup:
    """What a compiled learner depends on: its hyper-parameters, the step budget (the actor's
    cosine horizon) and the compile mode. Hashable, so compiled functions are cached on it."""

    hp: Any  # IQLConfig for IQL, BCConfig for BC
    steps: int
    fast_compile: bool = False

    def compiler_options(self) -> dict | None:
        if not self.fast_compile:
            return None
        return {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}


def optimizers(setup: Setup) -> tuple[optax.GradientTransformation, ...]:
    """(actor, value, critic) Adam optimisers; the actor's rate is cosine-decayed to 0."""
    cfg = setup.hp
    actor_lr = optax.cosine_decay_schedule(cfg.actor_lr, decay_steps=setup.steps)
    return optax.adam(actor_lr), optax.adam(cfg.value_lr), optax.adam(cfg.critic_lr)


def init_state(setup: Setup, seed: int | jax.Array, obs_dim: int, act_dim: int) -> TrainState:
    """Initial state of one seed; depends only on `seed`."""
    cfg = setup.hp
    key = jax.random.PRNGKey(seed)
    key, k_actor, k_value, k_critic = jax.random.split(key, 4)
    actor = nets.init_actor(k_actor, obs_dim, act_dim, cfg.hidden_dims, cfg.init_gain)
    value = nets.init_value(k_value, obs_dim, cfg.hidden_dims, cfg.init_gain)
    critic = nets.init_critic(k_critic, obs_dim, act_dim, cfg.hidden_dims, cfg.init_gain)
    actor_tx, value_tx, critic_tx = optimizers(setup)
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


def stack_seeds(init: Callable[[jax.Array], Any], seeds: Sequence[int]) -> Any:
    """States of several seeds stacked on a leading axis (each seed initialised on its own:
    one jit of the vmapped initialiser hung XLA:CPU with jax 0.10.2 on this machine), with
    LAPACK on one thread, so that a seed's initial parameters do not depend on the
    machine's core count (infra.machine.one_blas_thread)."""
    with one_blas_thread():
        states = [jax.device_get(init(jnp.int32(s))) for s in seeds]
    return jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs)), *states)


def init_states(setup: Setup, seeds: Sequence[int], obs_dim: int, act_dim: int) -> TrainState:
    """States of several seeds stacked on a leading axis."""
    return stack_seeds(_jitted_init(setup, obs_dim, act_dim), seeds)


@lru_cache(maxsize=32)
def _jitted_init(setup: Setup, obs_dim: int, act_dim: int):
    return jax.jit(partial(init_state, setup, obs_dim=obs_dim, act_dim=act_dim),
                   compiler_options=setup.compiler_options())


def sample_batch(data: Batch, key: jax.Array, batch_size: int) -> Batch:
    """Uniform minibatch (with replacement) drawn on device."""
    n = data.rewards.shape[0]
    idx = jax.random.randint(key, (batch_size,), 0, n)
    return jax.tree_util.tree_map(lambda x: x[idx], data)


def apply_updates(tx: optax.GradientTransformation, grads, opt_state, params):
    updates, opt_state = tx.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state


def actor_step(setup: Setup, tx: optax.GradientTransformation, actor: nets.Params, actor_opt,
               obs: jax.Array, act: jax.Array, weights: jax.Array):
    """One weighted log-likelihood step of the Gaussian actor: (actor, actor_opt, loss)."""
    cfg = setup.hp

    def a_loss_fn(ap):
        mean = nets.actor_mean(ap, obs)
        log_std = nets.actor_log_std(ap, cfg.log_std_min, cfg.log_std_max)
        return losses.actor_loss(losses.gaussian_log_prob(mean, log_std, act), weights)

    a_loss, a_grads = jax.value_and_grad(a_loss_fn)(actor)
    actor, actor_opt = apply_updates(tx, a_grads, actor_opt, actor)
    return actor, actor_opt, a_loss


def update(setup: Setup, state: TrainState, batch: Batch) -> tuple[TrainState, dict]:
    """One IQL gradient step of one seed."""
    cfg: IQLConfig = setup.hp
    actor_tx, value_tx, critic_tx = optimizers(setup)
    obs, act = batch.observations, batch.actions
    b = obs.shape[0]

    # 1) V: expectile regression onto the min of the *target* twin Q.
    target_q = jnp.min(nets.critic(state.target_critic, obs, act), axis=0)  # [B]

    def v_loss_fn(vp):
        return losses.value_loss(nets.value(vp, obs), target_q, cfg.expectile)

    v_loss, v_grads = jax.value_and_grad(v_loss_fn)(state.value)
    value, value_opt = apply_updates(value_tx, v_grads, state.value_opt, state.value)
    # the updated V at s (advantage) and s' (TD target) in one forward pass
    v_both = nets.value(value, jnp.concatenate([obs, batch.next_observations], axis=0))
    v_new, next_v = v_both[:b], v_both[b:]
    adv = target_q - v_new
    weights = losses.awr_weights(adv, cfg.temperature, cfg.max_weight)
    metrics = {"v_loss": v_loss, "adv_mean": jnp.mean(adv), "weight_mean": jnp.mean(weights)}

    # 2) actor: advantage-weighted log-likelihood of the dataset actions.
    actor, actor_opt, metrics["actor_loss"] = actor_step(
        setup, actor_tx, state.actor, state.actor_opt, obs, act, weights)

    # 3) twin Q onto r + gamma * (1 - terminal) * V_new(s').
    target = losses.td_target(batch.rewards, batch.masks, next_v, cfg.discount)

    def q_loss_fn(cp):
        return losses.critic_loss(nets.critic(cp, obs, act), target)

    q_loss, q_grads = jax.value_and_grad(q_loss_fn)(state.critic)
    critic, critic_opt = apply_updates(critic_tx, q_grads, state.critic_opt, state.critic)
    # 4) Polyak update of the target twin Q.
    target_critic = jax.tree_util.tree_map(
        lambda t, o: losses.polyak(t, o, cfg.tau), state.target_critic, critic)
    metrics["q_loss"] = q_loss

    new_state = TrainState(actor, actor_opt, value, value_opt, critic, critic_opt,
                           target_critic, state.rng, state.step + 1)
    return new_state, metrics


def scan_updates(update_fn: Callable, batch_size: int, state: Any, data: Batch,
                 n_updates: int) -> tuple[Any, dict]:
    """`n_updates` sampled updates of one seed in a lax.scan; metrics are chunk means. The
    state must have `rng` and `step` fields."""

    def body(st, _):
        rng, key = jax.random.split(st.rng)
        st = st._replace(rng=rng)
        return update_fn(st, sample_batch(data, key, batch_size))

    state, metrics = jax.lax.scan(body, state, None, length=n_updates)
    return state, jax.tree_util.tree_map(jnp.mean, metrics)


def train_steps(setup: Setup, state: TrainState, data: Batch,
                n_updates: int) -> tuple[TrainState, dict]:
    """`n_updates` IQL updates of one seed."""
    return scan_updates(partial(update, setup), setup.hp.batch_size, state, data, n_updates)


def vmapped_train_fn(steps_fn: Callable, setup: Setup) -> Callable:
    """Jitted (states[S], data, n_updates) -> (states, metrics[S]) of a one-seed
    `steps_fn(setup, state, data, n_updates)`; seeds are vmapped, the data set is shared,
    state buffers are donated. Nothing couples the seeds."""

    def fn(states, data: Batch, n_updates: int):
        one = partial(steps_fn, setup, data=data, n_updates=n_updates)
        return jax.vmap(one)(states)

    return jax.jit(fn, static_argnums=2, donate_argnums=0,
                   compiler_options=setup.compiler_options())


@lru_cache(maxsize=64)
def jitted_init(init_fn: Callable, setup: Setup, obs_dim: int, act_dim: int) -> Callable:
    """Jitted one-seed initialiser seed -> state of a learner's
    `init_fn(setup, seed, obs_dim, act_dim)`, cached per learner and setup."""
    return jax.jit(partial(init_fn, setup, obs_dim=obs_dim, act_dim=act_dim),
                   compiler_options=setup.compiler_options())


@lru_cache(maxsize=64)
def cached_train_fn(steps_fn: Callable, setup: Setup) -> Callable:
    """`vmapped_train_fn(steps_fn, setup)`, compiled once per learner and setup."""
    return vmapped_train_fn(steps_fn, setup)


@lru_cache(maxsize=32)
def make_train_fn(setup: Setup) -> Callable[[TrainState, Batch, int], tuple[TrainState, dict]]:
    """Jitted seed-vectorised IQL training call (see `vmapped_train_fn`)."""
    return vmapped_train_fn(train_steps, setup)


@lru_cache(maxsize=32)
def make_policy_fn(fast_compile: bool = False) -> Callable[[nets.Params, jax.Array], jax.Array]:
    """Jitted deterministic policy over seeds: (actor params[S], obs [S, E, D]) -> [S, E, A]."""
    options = Setup(None, 1, fast_compile).compiler_options()
    return jax.jit(jax.vmap(nets.deterministic_action), compiler_options=options)


@lru_cache(maxsize=32)
def make_update_fn(setup: Setup) -> Callable[[TrainState, Batch], tuple[TrainState, dict]]:
    """Jitted single-seed `update` (for inspection and tests)."""
    return jax.jit(partial(update, setup), compiler_options=setup.compiler_options())


def actor_policy(setup: Setup, actor: nets.Params) -> Policy:
    """Evaluation policy of stacked actor parameters; observations [S, E, D]."""
    policy_fn = make_policy_fn(setup.fast_compile)

    def policy(obs: np.ndarray) -> np.ndarray:
        return np.asarray(policy_fn(actor, np.asarray(obs, np.float32)))

    return policy


class ActorLearner:
    """The parts of the interface shared by learners whose state has an `actor`, `rng` and
    `step` (IQL and BC)."""

    name = "actor"

    def __init__(self, hp: Any, steps: int, fast_compile: bool = False) -> None:
        self.setup = Setup(hp, int(steps), bool(fast_compile))

    def step(self, state: Any) -> int:
        return int(state.step[0])

    def policy(self, state: Any) -> Policy:
        return actor_policy(self.setup, state.actor)

    def policy_params(self, state: Any) -> Any:
        return jax.device_get(state.actor)

    def to_checkpoint(self, state: Any) -> Any:
        return jax.device_get(state)

    def from_checkpoint(self, tree: Any) -> Any:
        return jax.tree_util.tree_map(jnp.asarray, tree)


class IQLLearner(ActorLearner):
    """IQL under the infra.learner.OfflineLearner interface."""

    name = "iql"

    def init(self, seeds: Sequence[int], obs_dim: int, act_dim: int) -> TrainState:
        return init_states(self.setup, seeds, obs_dim, act_dim)

    def train(self, state: TrainState, data: Batch, n_updates: int) -> tuple[TrainState, dict]:
        return make_train_fn(self.setup)(state, data, n_updates)
