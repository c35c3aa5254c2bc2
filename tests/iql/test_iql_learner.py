"""The update step: target moves by tau, learners, learning, vectorisation, determinism."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from iql import bc, learner
from iql import data as data_mod
from iql import networks as nets
from iql.train import device_data
from tests.iql.helpers import ACT_DIM, OBS_DIM, synthetic_arrays, tiny_config


def _data(**kw):
    return device_data(data_mod.prepare(synthetic_arrays(**kw), "labels", 1000.0))


def _batch(data, n=32):
    return jax.tree_util.tree_map(lambda x: x[:n], data)


def _leaves(tree):
    return jax.tree_util.tree_leaves(tree)


def test_update_shapes_and_target_moves_by_exactly_tau():
    cfg = tiny_config(tau=0.05)
    state = learner.init_state(cfg.setup, 0, OBS_DIM, ACT_DIM)
    batch = _batch(_data())
    new, metrics = learner.make_update_fn(cfg.setup)(state, batch)
    assert int(new.step) == 1
    for k in ("v_loss", "q_loss", "actor_loss", "adv_mean", "weight_mean"):
        assert metrics[k].shape == () and np.isfinite(float(metrics[k])), k
    for old_t, new_c, new_t in zip(_leaves(state.target_critic), _leaves(new.critic),
                                   _leaves(new.target_critic), strict=True):
        np.testing.assert_allclose(new_t - old_t, 0.05 * (new_c - old_t), rtol=1e-4, atol=1e-7)
    # every network actually changed
    for name in ("actor", "value", "critic", "target_critic"):
        old, upd = _leaves(getattr(state, name)), _leaves(getattr(new, name))
        assert any(not np.array_equal(a, b) for a, b in zip(old, upd, strict=True)), name
    for old, upd in zip(_leaves(state), _leaves(new), strict=True):
        assert old.shape == upd.shape and old.dtype == upd.dtype


def test_value_regresses_onto_target_q_not_online_q():
    cfg = tiny_config()
    state = learner.init_state(cfg.setup, 0, OBS_DIM, ACT_DIM)
    batch = _batch(_data())
    # perturb the online critic only: the V step must not notice
    shifted = state._replace(critic=jax.tree_util.tree_map(lambda x: x + 1.0, state.critic))
    a, _ = learner.make_update_fn(cfg.setup)(state, batch)
    b, _ = learner.make_update_fn(cfg.setup)(shifted, batch)
    for x, y in zip(_leaves(a.value), _leaves(b.value), strict=True):
        np.testing.assert_array_equal(x, y)


def test_bc_uses_unit_weights_and_only_an_actor():
    cfg = tiny_config(learner="bc")
    state = bc.init_state(cfg.setup, 0, OBS_DIM, ACT_DIM)
    assert set(state._fields) == {"actor", "actor_opt", "rng", "step"}
    batch = _batch(_data())._replace(rewards=jnp.full((32,), jnp.nan))  # rewards unused
    new, metrics = bc.make_update_fn(cfg.setup)(state, batch)
    assert set(metrics) == {"actor_loss"} and np.isfinite(float(metrics["actor_loss"]))
    mean = nets.actor_mean(state.actor, batch.observations)
    log_std = nets.actor_log_std(state.actor, cfg.log_std_min, cfg.log_std_max)
    from iql import losses
    expected = -jnp.mean(losses.gaussian_log_prob(mean, log_std, batch.actions))
    assert float(metrics["actor_loss"]) == pytest.approx(float(expected), rel=1e-5)
    # BC starts from the actor and PRNG stream IQL would start from
    iql_state = learner.init_state(tiny_config().setup, 0, OBS_DIM, ACT_DIM)
    for x, y in zip(_leaves((state.actor, state.rng)), _leaves((iql_state.actor, iql_state.rng)),
                    strict=True):
        np.testing.assert_array_equal(x, y)


def test_actor_learning_rate_decays_to_zero_at_the_last_step():
    cfg = tiny_config(steps=4)
    state = learner.init_state(cfg.setup, 0, OBS_DIM, ACT_DIM)
    batch = _batch(_data())
    update = learner.make_update_fn(cfg.setup)
    for _ in range(4):
        state, _ = update(state, batch)
    after, _ = update(state, batch)  # schedule is 0 from step `steps` on
    for x, y in zip(_leaves(state.actor), _leaves(after.actor), strict=True):
        np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, y)
               for x, y in zip(_leaves(state.value), _leaves(after.value), strict=True))


def _bandit(best: np.ndarray, n: int = 512, seed: int = 0) -> dict[str, np.ndarray]:
    """One-step episodes from one state; actions come from 4 candidates, the reward is highest
    for `best`, which is only 10 % of the data."""
    rng = np.random.default_rng(seed)
    cands = np.array([best, [-0.6, 0.6, 0.6], [0.0, 0.0, 0.0], [0.6, -0.6, -0.6]], np.float32)
    pick = rng.choice(4, size=n, p=[0.1, 0.3, 0.3, 0.3])
    act = cands[pick] + rng.normal(0, 0.02, (n, 3)).astype(np.float32)
    reward = -np.sum((act - best) ** 2, axis=1).astype(np.float32)
    obs = np.ones((n, 4), np.float32)
    return {
        "observations": obs, "actions": act, "next_observations": obs,
        "terminals": np.ones(n, bool), "timeouts": np.zeros(n, bool),
        "episode_ids": np.arange(n), "rewards": reward, "env_rewards": reward,
    }


def test_learns_the_best_in_data_action_on_a_bandit():
    best = np.array([0.6, 0.6, -0.6], np.float32)
    arrays = _bandit(best)
    cfg = tiny_config(hidden_dims=(32, 32), batch_size=128, steps=500, reward_scale=1.0,
                      temperature=30.0, expectile=0.9, actor_lr=3e-3, value_lr=3e-3,
                      critic_lr=3e-3, updates_per_call=500)
    data = device_data(data_mod.prepare(arrays, "labels", cfg.reward_scale))
    states = learner.init_states(cfg.setup, [0], 4, 3)
    states, metrics = learner.make_train_fn(cfg.setup)(states, data, 500)
    actor = jax.tree_util.tree_map(lambda x: x[0], states.actor)
    action = np.asarray(nets.deterministic_action(actor, jnp.ones((1, 4))))[0]
    np.testing.assert_allclose(action, best, atol=0.05)
    # behaviour cloning would return the data mean, which is far from the best action
    assert np.abs(arrays["actions"].mean(0) - best).max() > 0.4
    # V approaches the value of the best action (an upper expectile of Q over the data)
    value = jax.tree_util.tree_map(lambda x: x[0], states.value)
    assert float(nets.value(value, jnp.ones((1, 4)))[0]) > float(np.mean(arrays["rewards"]))


def test_seed_in_a_batch_matches_seed_alone():
    cfg = tiny_config()
    data = _data()
    fn = learner.make_train_fn(cfg.setup)
    batch3, _ = fn(learner.init_states(cfg.setup, [0, 1, 2], OBS_DIM, ACT_DIM), data, 20)
    alone, _ = fn(learner.init_states(cfg.setup, [1], OBS_DIM, ACT_DIM), data, 20)
    for x, y in zip(_leaves(batch3), _leaves(alone), strict=True):
        np.testing.assert_allclose(np.asarray(x)[1], np.asarray(y)[0], rtol=2e-5, atol=2e-6)
    # and the seeds differ from each other
    a0 = np.asarray(batch3.actor["mean"]["w"][0])
    assert not np.allclose(a0[0], a0[1])


def test_deterministic_given_seed_and_chunking():
    cfg = tiny_config()
    data = _data()
    fn = learner.make_train_fn(cfg.setup)
    s1, _ = fn(learner.init_states(cfg.setup, [3, 4], OBS_DIM, ACT_DIM), data, 20)
    s2, _ = fn(learner.init_states(cfg.setup, [3, 4], OBS_DIM, ACT_DIM), data, 10)
    s2, _ = fn(s2, data, 10)
    s3, _ = fn(learner.init_states(cfg.setup, [3, 4], OBS_DIM, ACT_DIM), data, 20)
    for x, y, z in zip(_leaves(s1), _leaves(s2), _leaves(s3), strict=True):
        np.testing.assert_array_equal(x, z)
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-7)


def test_policy_fn_is_vmapped_over_seeds():
    cfg = tiny_config()
    states = learner.init_states(cfg.setup, [0, 1], OBS_DIM, ACT_DIM)
    obs = np.random.default_rng(0).normal(size=(2, 5, OBS_DIM)).astype(np.float32)
    act = np.asarray(learner.make_policy_fn(cfg)(states.actor, obs))
    assert act.shape == (2, 5, ACT_DIM) and np.abs(act).max() <= 1.0
    one = jax.tree_util.tree_map(lambda x: x[1], states.actor)
    np.testing.assert_allclose(act[1], nets.deterministic_action(one, obs[1]), rtol=1e-6)
