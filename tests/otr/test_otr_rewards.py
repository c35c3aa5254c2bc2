"""Rewards of the labelling pipeline: invariances, top-1 choice, options, edge cases."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from otr_synth import smooth_trajectory

from otr import OTRConfig, compute_rewards
from otr.rewards import squash, top1
from otr.validation import InputError

DIM = 6
STEPS = 30  # experts and the longest trajectory
CFG = OTRConfig(pad_multiple=32)  # most tests then share one compiled 32 x 32 shape


def cfg(**changes: object) -> OTRConfig:
    return dataclasses.replace(CFG, **changes)


def _experts(rng: np.random.Generator, k: int = 3) -> list[np.ndarray]:
    return [smooth_trajectory(rng, STEPS, DIM) for _ in range(k)]


def _trajs(rng: np.random.Generator, lengths=(STEPS, 11, 1, 24)) -> list[np.ndarray]:
    return [smooth_trajectory(rng, n, DIM) for n in lengths]


def test_rewards_have_one_value_per_step_in_range(rng: np.random.Generator) -> None:
    trajs, experts = _trajs(rng), _experts(rng)
    out = compute_rewards(trajs, experts, CFG)
    assert [len(r) for r in out.rewards] == [len(t) for t in trajs]
    for r in out.rewards:
        assert r.dtype == np.float32
        assert np.all(np.isfinite(r)) and np.all(r > 0) and np.all(r <= 5.0)
        # cosine costs lie in [0, 2], hence rewards in [alpha e^-2beta, alpha]
        assert np.all(r >= 5.0 * np.exp(-2.0) - 1e-6)
    assert out.expert_index.dtype == np.int64 and out.scores.shape == (4, 3)
    for i, r in enumerate(out.rewards):
        np.testing.assert_allclose(out.scores[i, out.expert_index[i]], r.sum(), rtol=1e-5)
        assert out.expert_index[i] == np.argmax(out.scores[i])


def test_padding_a_trajectory_does_not_change_its_rewards(rng: np.random.Generator) -> None:
    trajs, experts = _trajs(rng), _experts(rng)
    experts[2] = experts[2][:21]
    alone = compute_rewards(trajs[1:2], experts, OTRConfig())  # 11 x 30 steps
    batch = compute_rewards(trajs, experts, CFG)  # padded to 32 x 32 steps
    np.testing.assert_allclose(batch.rewards[1], alone.rewards[0], atol=1e-6)
    assert batch.expert_index[1] == alone.expert_index[0]
    np.testing.assert_allclose(batch.scores[1], alone.scores[0], rtol=1e-6)


def test_reordering_experts_does_not_change_the_result(rng: np.random.Generator) -> None:
    trajs, experts = _trajs(rng), _experts(rng)
    experts[2] = experts[2][:17]  # experts of different lengths too
    perm = [2, 0, 1]
    a = compute_rewards(trajs, experts, CFG)
    b = compute_rewards(trajs, [experts[p] for p in perm], CFG)
    for ra, rb in zip(a.rewards, b.rewards, strict=True):
        np.testing.assert_allclose(ra, rb, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(perm)[b.expert_index], a.expert_index)
    np.testing.assert_allclose(a.scores, b.scores[:, np.argsort(perm)], rtol=1e-6)


def test_a_copy_of_an_expert_gets_the_highest_reward(rng: np.random.Generator) -> None:
    experts = _experts(rng)
    others = [smooth_trajectory(rng, STEPS, DIM) for _ in range(3)]
    noisy = experts[1] + 0.3 * rng.normal(size=experts[1].shape).astype(np.float32)
    trajs = others + [noisy, experts[1].copy()]
    out = compute_rewards(trajs, experts, CFG)
    means = [r.mean() for r in out.rewards]
    assert int(np.argmax(means)) == 4
    assert out.expert_index[4] == 1 and out.expert_index[3] == 1
    # self-matching is not exactly cost 0 at eps = 0.01 (entropic blur), but close
    assert means[4] > 5.0 * np.exp(-0.05)


def test_zero_norm_states_get_cost_one_never_nan(rng: np.random.Generator) -> None:
    experts = _experts(rng)
    experts[0][3] = 0.0  # a zero state in an expert as well
    traj = smooth_trajectory(rng, 20, DIM)
    traj[[0, 7, 19]] = 0.0
    out = compute_rewards([traj, np.zeros((4, DIM), np.float32)], experts, CFG)
    for r in out.rewards:
        assert np.all(np.isfinite(r))
    np.testing.assert_allclose(out.rewards[0][[0, 7, 19]], 5.0 * np.exp(-1.0), rtol=1e-5)
    np.testing.assert_allclose(out.rewards[1], 5.0 * np.exp(-1.0), rtol=1e-5)


def test_single_step_trajectories_and_experts(rng: np.random.Generator) -> None:
    trajs = [smooth_trajectory(rng, 1, DIM), smooth_trajectory(rng, 5, DIM)]
    experts = [smooth_trajectory(rng, 1, DIM), smooth_trajectory(rng, 3, DIM)]
    out = compute_rewards(trajs, experts, CFG)
    for r in out.rewards:
        assert np.all(np.isfinite(r)) and np.all((r > 0) & (r <= 5.0))
    # one expert atom: the whole row goes to it, so c_t is the plain cosine distance
    one = compute_rewards(trajs, experts[:1], CFG)
    x, y = trajs[1].astype(np.float64), experts[0][0].astype(np.float64)
    cos = 1 - x @ y / (np.linalg.norm(x, axis=1) * np.linalg.norm(y) + 1e-8)
    np.testing.assert_allclose(one.rewards[1], 5.0 * np.exp(-cos), rtol=1e-5)


def test_alpha_beta_and_locomotion_variant(rng: np.random.Generator) -> None:
    trajs, experts = _trajs(rng), _experts(rng)[:1]  # one expert: no top-1 choice
    base = compute_rewards(trajs, experts, CFG)
    cbar = [-np.log(r / 5.0) for r in base.rewards]  # beta = 1
    loco = compute_rewards(trajs, experts, OTRConfig.locomotion(pad_multiple=32))
    other = compute_rewards(trajs, experts, cfg(alpha=2.0, beta=3.0))
    for c, rl, ro in zip(cbar, loco.rewards, other.rewards, strict=True):
        np.testing.assert_allclose(rl, 5.0 * np.exp(-5.0 / DIM * c), rtol=1e-5)
        np.testing.assert_allclose(ro, 2.0 * np.exp(-3.0 * c), rtol=1e-4)
    assert OTRConfig.locomotion().effective_beta(DIM) == pytest.approx(5.0 / DIM)


def test_use_actions_concatenates_atoms(rng: np.random.Generator) -> None:
    trajs, experts = _trajs(rng), _experts(rng)
    ta = [rng.uniform(-1, 1, (len(t), 3)).astype(np.float32) for t in trajs]
    ea = [rng.uniform(-1, 1, (len(e), 3)).astype(np.float32) for e in experts]
    with_actions = compute_rewards(trajs, experts, cfg(use_actions=True), ta, ea)
    joined = compute_rewards([np.hstack(p) for p in zip(trajs, ta, strict=True)],
                             [np.hstack(p) for p in zip(experts, ea, strict=True)], CFG)
    for a, b in zip(with_actions.rewards, joined.rewards, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match="no actions"):
        compute_rewards(trajs, experts, cfg(use_actions=True))


def test_standardize_uses_expert_statistics(rng: np.random.Generator) -> None:
    trajs, experts = _trajs(rng), _experts(rng)
    stacked = np.concatenate(experts).astype(np.float64)
    mean, std = stacked.mean(0), stacked.std(0)
    manual = compute_rewards([((t - mean) / std).astype(np.float32) for t in trajs],
                             [((e - mean) / std).astype(np.float32) for e in experts], CFG)
    auto = compute_rewards(trajs, experts, cfg(standardize=True))
    for a, b in zip(auto.rewards, manual.rewards, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-5)


def test_log_domain_float64_and_sqeuclidean_options(rng: np.random.Generator) -> None:
    trajs, experts = _trajs(rng), _experts(rng)
    base = compute_rewards(trajs, experts, CFG)
    ref = compute_rewards(trajs, experts, cfg(dtype="float64"), method="log")
    f64 = compute_rewards(trajs, experts, cfg(dtype="float64"))
    for a, b, c in zip(base.rewards, ref.rewards, f64.rewards, strict=True):
        assert b.dtype == np.float64
        np.testing.assert_allclose(a, b, atol=1e-5)
        np.testing.assert_allclose(c, b, atol=1e-12)
    sq = compute_rewards(trajs, experts, cfg(cost="sqeuclidean"))
    for r in sq.rewards:
        assert np.all(np.isfinite(r)) and np.all((r >= 0) & (r <= 5.0))


def test_tolerance_mode_runs(rng: np.random.Generator) -> None:
    trajs, experts = _trajs(rng), _experts(rng)
    out = compute_rewards(trajs, experts, cfg(iterations=3000, tolerance=1e-3, epsilon=0.05))
    assert np.all(out.marginal_error < 1e-3)


def test_squash_and_top1_units() -> None:
    mask = np.array([[True, True, False]])
    r = squash(np.array([[0.0, 1.0, 0.5]]), mask, 5.0, 2.0)
    np.testing.assert_allclose(r, [[5.0, 5.0 * np.exp(-2.0), 0.0]])
    rewards = np.array([[[1.0, 2.0, 9.0], [2.0, 1.0, 0.0], [0.5, 0.5, 0.0]]])
    best, winner, scores = top1(rewards, mask)  # padding is ignored: 3 = 3, tie -> index 0
    np.testing.assert_allclose(scores, [[3.0, 3.0, 1.0]])
    assert int(winner[0]) == 0
    np.testing.assert_allclose(best, rewards[:, 0])


@pytest.mark.parametrize(
    "trajs,message",
    [
        ([np.zeros((0, DIM), np.float32)], "zero-length"),
        ([np.full((3, DIM), np.nan, np.float32)], "non-finite"),
        ([np.full((3, DIM), np.inf, np.float32)], "non-finite"),
        ([np.ones((3, DIM + 1), np.float32)], "dimension"),
        ([np.ones(3, np.float32)], "2-D"),
        ([], "no trajectories"),
    ],
)
def test_bad_library_input_raises(rng: np.random.Generator, trajs, message) -> None:
    with pytest.raises(InputError, match=message):
        compute_rewards(trajs, _experts(rng), CFG)


def test_config_validation() -> None:
    for bad in ({"epsilon": 0.0}, {"iterations": 0}, {"alpha": -1.0}, {"cost": "l1"},
                {"tolerance": -1.0}, {"chunk_size": 0}, {"dtype": "float16"}):
        with pytest.raises(ValueError):
            OTRConfig(**bad)
    cfg = OTRConfig()
    assert dataclasses.asdict(cfg) == cfg.to_dict()
    assert (cfg.alpha, cfg.beta, cfg.epsilon, cfg.iterations) == (5.0, 1.0, 0.01, 100)
