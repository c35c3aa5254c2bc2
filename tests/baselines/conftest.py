"""Tiny SAC / DDPG settings so that a whole run takes about a second."""

from __future__ import annotations

import os

import pytest

from baselines.config import DDPGConfig, RunSettings, SACConfig

TINY_HP = {
    "sac": SACConfig(net_arch=(32, 32), batch_size=32, learning_starts=30),
    "ddpg": DDPGConfig(net_arch=(32, 32), batch_size=32, learning_starts=30),
}
TINY_RUN = RunSettings(steps=80, eval_every=20, eval_episodes=3, max_episode_steps=25)


@pytest.fixture(autouse=True)
def _keep_xla_flags(monkeypatch):
    """An sbx run on one thread sets XLA_FLAGS (baselines.sb3_runs.limit_threads); restore
    them after each test, so later tests and their subprocesses keep XLA's own threads."""
    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", ""))


@pytest.fixture
def tiny_hp():
    return TINY_HP


@pytest.fixture
def tiny_run():
    return TINY_RUN


def strip_times(records: list[dict]) -> list[dict]:
    """Records without their wall-clock and CPU seconds."""
    return [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")} for r in records]


@pytest.fixture
def without_times():
    return strip_times
