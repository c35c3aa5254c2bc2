"""The task's calibration: the expert tracks well, standing still does not."""

import numpy as np

from env.evaluation import rollout_batch
from env.expert import ExpertConfig, expert_action
from env.seeds import evaluation_seeds
from env.task import TaskConfig

TASK = TaskConfig()
SEEDS = evaluation_seeds(0, 20)[None]


def test_expert_keeps_cube_in_view_and_scores_high():
    config = ExpertConfig()
    result = rollout_batch(
        lambda obs: expert_action(obs[0], TASK, config)[None], SEEDS, task=TASK
    )
    assert np.mean(result.lengths == 500) >= 0.95
    assert result.normalized.mean() >= 0.9


def test_zero_action_scores_at_most_half():
    result = rollout_batch(lambda obs: np.zeros(obs.shape[:-1] + (3,)), SEEDS, task=TASK)
    assert result.normalized.mean() <= 0.5
