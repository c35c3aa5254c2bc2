"""TD3+BC: seeds independent under vectorisation, the folded policy equal to the trained one,
exact resume through the shared lifecycle, and a learning signal on data whose actions it
can clone."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from iql import data as data_mod
from iql import networks as nets
from iql import train
from iql.config import TD3BCConfig
from iql.learner import Batch, Setup
from iql.registry import learner_spec
from iql.td3bc import TD3BCLearner, folded_actor, init_state, make_train_fn, update
from tests.iql.helpers import fake_backend, synthetic_arrays, tiny_config, train_tiny

HP = TD3BCConfig(hidden_dims=(16, 16), batch_size=32)


def _data():
    return data_mod.prepare(synthetic_arrays(), "labels", None)


def _batch(data) -> Batch:
    return Batch(data.observations, data.actions, data.rewards, data.masks,
                 data.next_observations)


def test_a_registry_row_and_rewards_as_they_are():
    spec = learner_spec("td3bc")
    assert spec.config is TD3BCConfig and spec.rewards == ("labels", "true")
    raw = synthetic_arrays()
    np.testing.assert_array_equal(_data().rewards, raw["rewards"].astype(np.float32))


def test_seeds_train_alike_alone_or_vectorised():
    data = _data()
    learner = TD3BCLearner(HP, steps=20, fast_compile=True)
    both, _ = learner.train(learner.init([3, 4], data.obs_dim, data.act_dim), _batch(data), 7)
    alone, _ = learner.train(learner.init([4], data.obs_dim, data.act_dim), _batch(data), 7)
    for x, y in zip(jax.tree_util.tree_leaves(both), jax.tree_util.tree_leaves(alone),
                    strict=True):
        np.testing.assert_allclose(np.asarray(x)[1], np.asarray(y)[0], rtol=2e-5, atol=2e-6)


def test_the_actor_and_its_targets_move_every_policy_freq_steps():
    data = _data()
    setup = Setup(HP, 10, True)
    state = init_state(setup, 0, data.obs_dim, data.act_dim)
    state = state._replace(obs_mean=data.observations.mean(0),
                           obs_std=data.observations.std(0) + 1e-3)
    batch = jax.tree_util.tree_map(lambda x: x[:32], _batch(data))
    step = jax.jit(lambda s: update(setup, s, batch))
    one, metrics = step(state)
    two, _ = step(one)
    leaf = lambda p: np.asarray(p["mean"]["w"][0])  # noqa: E731
    assert np.array_equal(leaf(one.actor), leaf(state.actor))  # step 1: critics only
    assert not np.array_equal(leaf(two.actor), leaf(one.actor))  # step 2: the actor too
    assert not np.array_equal(leaf(two.target_actor), leaf(one.target_actor))
    assert np.isfinite(float(metrics["actor_loss"])) and float(metrics["q_loss"]) > 0


def test_the_folded_policy_acts_as_the_standardised_actor():
    data = _data()
    learner = TD3BCLearner(HP, steps=20, fast_compile=True)
    state, _ = learner.train(learner.init([0, 1], data.obs_dim, data.act_dim), _batch(data), 4)
    obs = np.asarray(data.observations[:6])
    raw = np.asarray(learner.policy(state)(np.stack([obs, obs])))
    for s in range(2):
        actor = jax.tree_util.tree_map(lambda x, s=s: x[s], state.actor)
        z = (obs - np.asarray(state.obs_mean[s])) / np.asarray(state.obs_std[s])
        np.testing.assert_allclose(raw[s], np.asarray(nets.deterministic_action(actor, z)),
                                   rtol=1e-4, atol=1e-5)
    params = learner.policy_params(state)
    assert set(params) == set(folded_actor(state))


@pytest.mark.slow
def test_with_alpha_zero_it_clones_the_data_actions():
    """alpha = 0 leaves only the behaviour-cloning term: the actor fits the actions."""
    arrays = synthetic_arrays(n_episodes=4, length=32)
    arrays["actions"] = np.tanh(arrays["observations"][:, :3] * 0.8).astype(np.float32)
    data = data_mod.prepare(arrays, "labels", None)
    hp = TD3BCConfig(hidden_dims=(32, 32), batch_size=64, alpha=0.0, policy_freq=1,
                     actor_lr=3e-3)
    learner = TD3BCLearner(hp, steps=400, fast_compile=True)
    state = learner.init([0], data.obs_dim, data.act_dim)
    obs = np.asarray(data.observations)[None]
    before = np.mean((learner.policy(state)(obs)[0] - np.asarray(data.actions)) ** 2)
    state, _ = make_train_fn(learner.setup)(state, _batch(data), 400)
    after = np.mean((learner.policy(state)(obs)[0] - np.asarray(data.actions)) ** 2)
    assert after < 0.2 * before, (before, after)


def test_resume_through_the_lifecycle_is_exact(tmp_path):
    cfg = tiny_config(learner="td3bc", eval_every=10, steps=30)
    data = _data()
    train_tiny(cfg, data, [0, 1], tmp_path / "full", fake_backend(), progress=False)
    with pytest.raises(KeyboardInterrupt):
        train_tiny(cfg, data, [0, 1], tmp_path / "part", fake_backend(fail_at_call=3),
                   progress=False)
    train_tiny(cfg, data, [0, 1], tmp_path / "part", fake_backend(), progress=False)

    def strip(run):
        return [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")}
                for r in train.read_records(run)]

    assert strip(tmp_path / "part") == strip(tmp_path / "full")
    assert {r["method"] for r in train.read_records(tmp_path / "full")} == {"td3bc"}
