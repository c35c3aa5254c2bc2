"""Short SAC / DDPG runs: result files in the shared schema, determinism, evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.evaluation import evaluate, sb3_policy
from baselines.run_state import RunPaths
from baselines.sb3_runs import build_model, train_run
from env import ActiveTrackEnv
from env.seeds import evaluation_seeds
from infra.jsonl import read_jsonl

SCHEMA_KEYS = {"schema", "method", "seed", "step", "returns", "lengths", "normalized_returns"}


@pytest.mark.parametrize("method", ["sac", "ddpg"])
def test_run_writes_schema_records_and_summary(tmp_path, tiny_hp, tiny_run, method):
    lines: list[str] = []
    summary = train_run(method, 4, tiny_run, tmp_path, tiny_hp[method], progress=lines.append)
    paths = RunPaths.of(tmp_path, method, 4)
    records = read_jsonl(paths.records)
    assert [r["step"] for r in records] == [0, 20, 40, 60, 80] == list(tiny_run.eval_steps())
    assert len(lines) == len(records)
    for record in records:
        assert SCHEMA_KEYS | {"wall_s", "cpu_s", "device"} == set(record)
        assert record["schema"] == 1 and record["method"] == method and record["seed"] == 4
        assert record["device"] == "cpu"
        assert len(record["returns"]) == len(record["lengths"]) == tiny_run.eval_episodes
        assert all(1 <= n <= tiny_run.max_episode_steps for n in record["lengths"])
        np.testing.assert_allclose(
            record["normalized_returns"], np.array(record["returns"]) / tiny_run.max_episode_steps
        )
    walls = [r["wall_s"] for r in records]
    assert walls == sorted(walls)
    assert json.loads(paths.summary.read_text()) == summary
    assert summary["finished"] and summary["steps"] == 80 and summary["sessions"] == 1
    assert summary["machine"]["device"] == "cpu" and summary["machine"]["torch_threads"] == 1
    assert summary["wall_s"] >= summary["train_s"] > 0 and summary["cpu_s"] > 0
    assert (tmp_path / summary["model"]).exists()
    leftovers = {p.name.split(".", 1)[1] for p in paths.checkpoints.iterdir()}
    assert leftovers == {"json", "model.zip"}  # replay buffer and env state dropped when done


def test_training_is_deterministic_given_the_seed(tmp_path, tiny_hp, tiny_run, without_times):
    quiet = lambda line: None  # noqa: E731
    for name in ("a", "b"):
        train_run("sac", 1, tiny_run, tmp_path / name, tiny_hp["sac"], progress=quiet)
    a, b = (read_jsonl(RunPaths.of(tmp_path / n, "sac", 1).records) for n in ("a", "b"))
    assert without_times(a) == without_times(b)
    other = train_run("sac", 2, tiny_run, tmp_path / "c", tiny_hp["sac"], progress=quiet)
    assert other["final_normalized_mean"] != pytest.approx(np.mean(a[-1]["normalized_returns"]))


def test_evaluation_is_deterministic_and_uses_held_out_seeds(tiny_hp, tiny_run):
    model = build_model("ddpg", tiny_hp["ddpg"], tiny_run, seed=0)
    model.learn(60)
    task = tiny_run.task()
    first = evaluate(sb3_policy(model), 7, 4, task)
    again = evaluate(sb3_policy(model), 7, 4, task)
    np.testing.assert_array_equal(first.returns, again.returns)
    np.testing.assert_array_equal(first.lengths, again.lengths)
    # The same episodes through the gym env and single-observation predict (batched matmuls
    # differ from single ones in the last float32 bits, hence the tolerance).
    for k, episode_seed in enumerate(evaluation_seeds(7, 4)):
        e = ActiveTrackEnv(task=task)
        obs, _ = e.reset(seed=int(episode_seed))
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = e.step(
                model.predict(obs, deterministic=True)[0]
            )
            total, done = total + reward, terminated or truncated
        assert total == pytest.approx(first.returns[0, k], rel=1e-5)
