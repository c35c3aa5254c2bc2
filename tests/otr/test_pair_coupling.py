"""pair_coupling: the cost and coupling of one (trajectory, expert) pair, as the labeller
makes them, so a figure of one pair shows what the labels were computed from."""

import numpy as np
import pytest

from otr.config import OTRConfig
from otr.labelling import compute_rewards, pair_coupling


@pytest.mark.parametrize("config", [OTRConfig(), OTRConfig(standardize=True, epsilon=0.05,
                                                              iterations=500)])
def test_one_pair_gives_the_labellers_rewards(config):
    rng = np.random.default_rng(0)
    experts = [rng.normal(size=(n, 5)) + 3.0 for n in (12, 9, 15)]
    trajectory = rng.normal(size=(10, 5)) + 3.0
    labels = compute_rewards([trajectory], experts, config)
    winner = int(labels.expert_index[0])
    cost, plan = pair_coupling(trajectory, experts, winner, config)
    assert cost.shape == plan.shape == (10, len(experts[winner]))
    np.testing.assert_allclose(plan.sum(axis=1), 1 / 10, rtol=1e-3)  # uniform row marginals
    row_cost = (cost * plan).sum(axis=1) / plan.sum(axis=1)
    rewards = config.alpha * np.exp(-config.effective_beta(5) * row_cost)
    np.testing.assert_allclose(rewards, labels.rewards[0], rtol=1e-4, atol=1e-5)


def test_standardised_atoms_change_the_cost():
    rng = np.random.default_rng(1)
    experts = [rng.normal(size=(8, 4)) * [1, 10, 100, 1000] for _ in range(2)]
    trajectory = rng.normal(size=(6, 4)) * [1, 10, 100, 1000]
    raw, _ = pair_coupling(trajectory, experts, 0, OTRConfig())
    std, _ = pair_coupling(trajectory, experts, 0, OTRConfig(standardize=True))
    assert not np.allclose(raw, std)
