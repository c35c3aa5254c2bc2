"""Data loading, reward rescaling, masks and the checkpoint format."""

from __future__ import annotations

import os

import jax.numpy as jnp
import numpy as np
import pytest

from iql import checkpoint
from iql import data as data_mod
from tests.iql.helpers import synthetic_arrays, write_npz


def test_reward_rescaling_uses_trajectory_return_range():
    arrays = synthetic_arrays(n_episodes=4, length=5)
    rets = [arrays["rewards"][arrays["episode_ids"] == e].sum() for e in range(4)]
    scale = 1000.0 / (max(rets) - min(rets))
    d = data_mod.prepare(arrays, "labels", 1000.0)
    assert d.reward_scale == pytest.approx(scale, rel=1e-5)
    np.testing.assert_allclose(d.rewards, arrays["rewards"] * scale, rtol=1e-5)
    t = data_mod.prepare(arrays, "true", 1000.0)  # ground-truth field
    env_rets = [arrays["env_rewards"][arrays["episode_ids"] == e].sum() for e in range(4)]
    np.testing.assert_allclose(t.rewards,
                               arrays["env_rewards"] * 1000 / (max(env_rets) - min(env_rets)),
                               rtol=1e-5)
    b = data_mod.prepare(arrays, "none", 1000.0)
    np.testing.assert_array_equal(b.rewards, 0.0)


def test_episode_totals_follow_the_runs_of_episode_ids():
    from contract.dataset import DatasetError, episode_lengths, episode_totals

    r = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    ids = np.array([7, 7, 3, 3, 3])
    np.testing.assert_allclose(episode_totals(r, ids), [3.0, 12.0])
    np.testing.assert_array_equal(episode_lengths(ids), [2, 3])
    with pytest.raises(DatasetError, match="not contiguous"):
        episode_totals(r, np.array([7, 3, 7, 3, 3]))


def test_masks_from_terminals_only():
    arrays = synthetic_arrays(n_episodes=2, length=3)
    d = data_mod.prepare(arrays, "labels", 1000.0)
    # episode 0 ends on a time-out (keeps bootstrapping), episode 1 on a terminal
    np.testing.assert_array_equal(d.masks, [1, 1, 1, 1, 1, 0])
    assert arrays["timeouts"][2] and not arrays["terminals"][2]


def test_equal_returns_cannot_be_rescaled():
    arrays = synthetic_arrays(n_episodes=2, length=3)
    arrays["rewards"] = np.ones_like(arrays["rewards"])
    with pytest.raises(ValueError, match="equal"):
        data_mod.prepare(arrays, "labels", 1000.0)


def test_load_checks_fields(tmp_path):
    arrays = synthetic_arrays(n_episodes=2, length=3)
    path = write_npz(tmp_path / "unlabelled.npz", arrays, drop=("rewards",))
    with pytest.raises(ValueError, match="rewards"):
        data_mod.load_npz(path, "labels")
    assert data_mod.load_npz(path, "none")["observations"].shape == (6, 15)
    assert "env_rewards" in data_mod.load_npz(path, "true")
    with pytest.raises(ValueError, match="not found"):
        data_mod.load_npz(tmp_path / "missing.npz", "labels")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="cannot read"):
        data_mod.load_npz(tmp_path / "junk.npz", "labels")


def test_checkpoint_roundtrip_is_exact_and_atomic(tmp_path):
    tree = {"a": [jnp.arange(3.0), jnp.ones((2, 2), jnp.int32)], "b": (jnp.float32(0.5),)}
    path = tmp_path / "ckpt.npz"
    checkpoint.save(path, tree, {"step": 7})
    loaded, meta = checkpoint.load(path, tree)
    assert meta == {"step": 7}
    for x, y in zip(jax_leaves(tree), jax_leaves(loaded), strict=True):
        np.testing.assert_array_equal(x, y)
        assert np.asarray(x).dtype == y.dtype
    assert os.listdir(tmp_path) == ["ckpt.npz"]  # no temp file left behind
    with pytest.raises(ValueError):
        checkpoint.load(path, {"a": [jnp.arange(4.0), jnp.ones((2, 2), jnp.int32)],
                               "b": (jnp.float32(0.5),)})


def jax_leaves(tree):
    import jax

    return jax.tree_util.tree_leaves(tree)
