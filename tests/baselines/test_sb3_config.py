"""Hyper-parameter dataclasses: SB3 defaults, their mapping onto SB3, and run schedules."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest
from stable_baselines3 import DDPG, SAC

from baselines.config import DDPGConfig, RunSettings, SACConfig, default_hyperparameters
from baselines.sb3_runs import build_model


@pytest.mark.parametrize("config, algorithm", [(SACConfig(), SAC), (DDPGConfig(), DDPG)])
def test_defaults_are_sb3_defaults(config, algorithm):
    defaults = {
        name: p.default for name, p in inspect.signature(algorithm.__init__).parameters.items()
    }
    for field in dataclasses.fields(config):
        if field.name in defaults:
            assert getattr(config, field.name) == defaults[field.name], field.name


def test_ddpg_noise_and_architectures_reach_sb3():
    run = RunSettings(steps=5000)
    ddpg = build_model("ddpg", DDPGConfig(), run, seed=0)
    assert ddpg.action_noise is not None
    np.testing.assert_allclose(ddpg.action_noise._sigma, [0.1, 0.1, 0.1])
    assert ddpg.actor.net_arch == [400, 300] and ddpg.critic.n_critics == 1
    assert ddpg.replay_buffer.handle_timeout_termination
    assert ddpg.replay_buffer.buffer_size == 5000  # capped at the budget: never wraps
    sac = build_model("sac", SACConfig(), run, seed=0)
    assert sac.action_noise is None and sac.critic.n_critics == 2
    assert sac.actor.net_arch == [256, 256] and sac.target_entropy == -3.0
    assert sac.replay_buffer.handle_timeout_termination
    assert str(sac.device) == "cpu"


def test_eval_steps_include_zero_and_the_last_step():
    assert RunSettings(steps=100, eval_every=40).eval_steps() == (0, 40, 80, 100)
    assert RunSettings(steps=100_000, eval_every=10_000).eval_steps()[-2:] == (90_000, 100_000)
    assert len(RunSettings().eval_steps()) == 11


@pytest.mark.parametrize(
    "bad", [{"steps": 0}, {"eval_every": -1}, {"eval_episodes": 0}, {"eval_episodes": 1001}]
)
def test_run_config_rejects_bad_values(bad):
    with pytest.raises(ValueError):
        RunSettings(**bad)


def test_hyperparameters_are_frozen_and_validated():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SACConfig().learning_rate = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        SACConfig(activation="gelu")
    with pytest.raises(ValueError):
        default_hyperparameters("td3")
