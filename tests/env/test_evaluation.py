"""The shared evaluation protocol and result schema."""

import json

import numpy as np

from env.evaluation import eval_record, rollout_batch
from env.seeds import evaluation_seeds
from env.task import TaskConfig
from infra.jsonl import append_jsonl, read_jsonl

TASK = TaskConfig(max_steps=50)


def random_policy(seed):
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1, 1, obs.shape[:-1] + (3,))


def test_rollout_shapes_and_paths():
    seeds = np.stack([evaluation_seeds(k, 4) for k in range(2)])
    result = rollout_batch(random_policy(0), seeds, keep_paths=2, task=TASK)
    assert result.returns.shape == (2, 4) and result.lengths.shape == (2, 4)
    assert np.all((result.lengths >= 1) & (result.lengths <= 50))
    assert len(result.paths) == 2 and len(result.paths[0]) == 2
    path = result.paths[1][0]
    assert path["cube_xy"].shape == (result.lengths[1, 0] + 1, 2)
    assert path["aim_xy"].shape == path["cube_xy"].shape
    np.testing.assert_allclose(result.normalized, result.returns / 50)


def test_rollout_is_deterministic():
    seeds = evaluation_seeds(3, 5)[None]
    a = rollout_batch(random_policy(1), seeds, task=TASK)
    b = rollout_batch(random_policy(1), seeds, task=TASK)
    np.testing.assert_array_equal(a.returns, b.returns)
    np.testing.assert_array_equal(a.lengths, b.lengths)


def test_groups_do_not_interact():
    seeds = np.stack([evaluation_seeds(k, 3) for k in range(3)])
    together = rollout_batch(lambda o: np.zeros(o.shape[:-1] + (3,)), seeds, task=TASK)
    alone = rollout_batch(lambda o: np.zeros(o.shape[:-1] + (3,)), seeds[1:2], task=TASK)
    np.testing.assert_array_equal(together.returns[1], alone.returns[0])


def test_record_schema_roundtrip(tmp_path):
    record = eval_record("zero", 2, 1000, np.array([250.0, 100.0]), [500, 200], wall_s=1.5)
    assert record["normalized_returns"] == [0.5, 0.2]
    path = tmp_path / "runs.jsonl"
    append_jsonl(path, [record, record])
    assert read_jsonl(path) == [json.loads(json.dumps(record))] * 2
