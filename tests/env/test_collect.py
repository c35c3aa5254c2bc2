"""Dataset schema, determinism and the collect CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest

from env.collect import DATASET_KEYS, collect, mixture_plan
from env.seeds import evaluation_seeds, expert_seeds, unlabeled_seeds
from env.task import OBS_DIM, TaskConfig


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    task = TaskConfig(max_steps=60)
    collect(out, seed=3, n_experts=2, n_unlabeled=8, task=task)
    return out, task


def test_schema(small_dataset):
    out, task = small_dataset
    for name, n_episodes in (("experts", 2), ("unlabeled", 8)):
        data = np.load(out / f"{name}.npz")
        assert set(DATASET_KEYS) <= set(data.files)
        n = len(data["actions"])
        assert data["observations"].shape == (n, OBS_DIM)
        assert data["next_observations"].shape == (n, OBS_DIM)
        assert data["actions"].shape == (n, 3) and data["actions"].dtype == np.float32
        assert data["observations"].dtype == np.float32
        assert data["terminals"].dtype == bool and data["timeouts"].dtype == bool
        ids = data["episode_ids"]
        assert np.all(np.diff(ids) >= 0) and set(ids) == set(range(n_episodes))
        assert np.all(np.abs(data["actions"]) <= 1.0)
        for episode in range(n_episodes):
            rows = np.nonzero(ids == episode)[0]
            ends = data["terminals"][rows] | data["timeouts"][rows]
            assert ends[-1] and not ends[:-1].any()
            assert not (data["terminals"][rows[-1]] and data["timeouts"][rows[-1]])
            if data["timeouts"][rows[-1]]:
                assert len(rows) == task.max_steps
            np.testing.assert_array_equal(
                data["observations"][rows[1:]], data["next_observations"][rows[:-1]]
            )
        meta = json.loads((out / f"{name}.json").read_text())
        assert len(meta["episode_seeds"]) == n_episodes and meta["seed"] == 3
        assert meta["task"]["max_steps"] == task.max_steps


def test_collect_is_deterministic(small_dataset, tmp_path):
    out, task = small_dataset
    collect(tmp_path, seed=3, n_experts=2, n_unlabeled=8, task=task)
    for name in ("experts", "unlabeled"):
        a, b = np.load(out / f"{name}.npz"), np.load(tmp_path / f"{name}.npz")
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key])


def test_seed_ranges_are_disjoint():
    dataset = set(expert_seeds(0, 1000)) | set(unlabeled_seeds(999, 1000))
    dataset |= {int(s) for k in range(1000) for s in expert_seeds(k, 10)}
    dataset |= {int(s) for k in range(1000) for s in unlabeled_seeds(k, 100)}
    evaluation = {int(s) for k in range(1000) for s in evaluation_seeds(k, 10)}
    assert not dataset & evaluation


def test_mixture_plan_covers_every_behaviour():
    plan = mixture_plan(100)
    assert len(plan) == 100 and len({spec.name for spec in plan}) == 8
    assert len(mixture_plan(10)) == 10


@pytest.mark.parametrize(
    "args",
    [
        ["collect"],
        ["collect", "--out", "X", "--experts", "0"],
        ["collect", "--out", "X", "--seed", "1000"],
        ["collect", "--out", "X", "--trajectory", "circle"],
        ["record", "--out", "x.txt"],
        ["record", "--out", "x.rrd", "--episode-seed", "5", "--eval-episode", "1"],
        ["record", "--out", "x.rrd", "--episode-seed", "5", "--eval-episode", "0"],
        ["record", "--out", "x.rrd", "--episode-seed", "5", "--run-seed", "2"],
        ["record", "--out", "x.rrd", "--episode-seed", "-5"],
        ["record", "--out", "x.rrd", "--eval-episode", "1000"],
        ["launch"],
    ],
)
def test_cli_bad_arguments(args, tmp_path):
    args = [a.replace("X", str(tmp_path / "out")) for a in args]
    proc = subprocess.run([sys.executable, "-m", "env", *args], capture_output=True, text=True)
    assert proc.returncode != 0
    assert proc.stderr.strip().count("\n") == 0 and proc.stderr.startswith("error:")
    assert not (tmp_path / "out").exists()


def test_best_episodes_subset(small_dataset, tmp_path):
    out, _ = small_dataset
    proc = subprocess.run(
        [sys.executable, "-m", "env", "subset", "--data", str(out / "unlabeled.npz"),
         "--best", "2", "--out", str(tmp_path / "best.npz")],
        capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stderr
    full, best = np.load(out / "unlabeled.npz"), np.load(tmp_path / "best.npz")
    returns = np.bincount(full["episode_ids"], weights=full["env_rewards"])
    top = np.sort(np.argsort(-returns)[:2])
    assert set(best["episode_ids"]) == {0, 1}
    np.testing.assert_array_equal(best["episode_seeds"], full["episode_seeds"][top])
    rows = np.isin(full["episode_ids"], top)
    np.testing.assert_array_equal(best["observations"], full["observations"][rows])
    bad = subprocess.run(
        [sys.executable, "-m", "env", "subset", "--data", str(out / "unlabeled.npz"),
         "--best", "99", "--out", str(tmp_path / "x.npz")],
        capture_output=True, text=True,
    )
    assert bad.returncode == 1 and not (tmp_path / "x.npz").exists()


def test_the_medium_mixture_leaves_out_the_near_expert_behaviours():
    from env.behaviour import MIXTURES
    from env.collect import mixture_plan

    plan = mixture_plan(100, "medium-v1")
    assert len(plan) == 100 and {s.name for s in plan} == {s.name for s, _ in MIXTURES["medium-v1"]}
    assert not {"noisy-0.3", "noisy-0.8", "lapses"} & {s.name for s in plan}
    assert mixture_plan(100) == mixture_plan(100, "mixed-v1")


@pytest.mark.slow
def test_the_regimes_order_by_return(tmp_path):
    """low-v1 < medium-v1 < mixed-v1 in mean return, and low-v1 is mostly far from expert."""
    means = {}
    for seed, mixture in enumerate(("low-v1", "medium-v1", "mixed-v1")):
        collect(tmp_path / mixture, seed=900 + seed, n_experts=1, n_unlabeled=20,
                mixture=mixture)
        values = np.array(json.loads((tmp_path / mixture / "unlabeled.json").read_text())
                          ["normalized_returns"])
        means[mixture] = values.mean()
        if mixture == "low-v1":
            assert np.mean(values > 0.8) <= 0.1
    assert means["low-v1"] < means["medium-v1"] < means["mixed-v1"]
