"""Zero, random and expert policies under the shared protocol: reproducible scores."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.reference import reference_record, write_reference
from env.task import TaskConfig
from infra.jsonl import read_jsonl

TASK = TaskConfig(max_steps=60)


def scores(record: dict) -> list[float]:
    return record["normalized_returns"]


@pytest.mark.parametrize("name", ["zero", "random", "expert"])
def test_reference_scores_are_reproducible(tmp_path, name, without_times):
    first = write_reference(name, 3, tmp_path / "a", 4, TASK)
    again = write_reference(name, 3, tmp_path / "b", 4, TASK)
    assert without_times([first]) == without_times([again])
    (stored,) = read_jsonl(tmp_path / "a" / name / "seed3.jsonl")
    assert stored == first
    assert stored["method"] == name and stored["step"] == 0 and stored["device"] == "cpu"
    assert len(stored["returns"]) == 4


def test_random_policy_follows_the_run_seed():
    a, b = (reference_record("random", seed, 4, TASK) for seed in (0, 1))
    assert scores(a) != scores(b)
    assert scores(reference_record("random", 0, 4, TASK)) == scores(a)


def test_expert_beats_standing_still():
    expert = np.mean(scores(reference_record("expert", 0, 5, TASK)))
    zero = np.mean(scores(reference_record("zero", 0, 5, TASK)))
    assert expert > zero + 0.2 and expert > 0.8


def test_unknown_reference_policy():
    with pytest.raises(ValueError):
        reference_record("oracle", 0, 1, TASK)


def test_non_finite_actions_stop_the_evaluation():
    import numpy as np
    import pytest

    from baselines.evaluation import per_observation, sb3_policy
    from infra.run import Diverged

    class NaNModel:
        def predict(self, obs, deterministic=True):
            return np.full((obs.shape[0], 3), np.nan, np.float32), None

    obs = np.zeros((1, 2, 15), np.float32)
    with pytest.raises(Diverged, match="by step 7: the policy returned 6 non-finite"):
        sb3_policy(NaNModel(), 7)(obs)
    with pytest.raises(Diverged, match="non-finite"):
        per_observation(lambda o: np.array([0.0, np.inf, 0.0]))(obs)
