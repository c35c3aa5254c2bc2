"""The frozen config: defaults, schedule of evaluations and validation."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from iql.config import IQLConfig


def test_defaults_follow_the_reference_settings():
    c = IQLConfig()
    assert c.hidden_dims == (256, 256) and c.batch_size == 256
    assert (c.actor_lr, c.value_lr, c.critic_lr) == (3e-4, 3e-4, 3e-4)
    assert (c.discount, c.tau, c.expectile, c.temperature, c.max_weight) == (
        0.99, 0.005, 0.7, 3.0, 100.0)
    assert (c.log_std_min, c.log_std_max) == (-5.0, 2.0)
    assert c.init_gain == pytest.approx(math.sqrt(2)) and c.reward_scale == 1000.0
    assert c.eval_every == 10_000 and c.eval_episodes == 10
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.tau = 0.1


def test_evaluation_and_path_steps():
    c = IQLConfig(steps=1_000_000)
    assert c.eval_steps()[:3] == (0, 10_000, 20_000) and c.eval_steps()[-1] == 1_000_000
    assert c.path_steps() == (10_000, 500_000, 1_000_000)
    odd = IQLConfig(steps=25, eval_every=10)
    assert odd.eval_steps() == (0, 10, 20, 25)
    assert IQLConfig(steps=20, eval_every=10, keep_paths_at=(0, 20)).path_steps() == (0, 20)


def test_roundtrip_through_json():
    c = IQLConfig(hidden_dims=(8, 8), steps=30, eval_every=10, keep_paths_at=(10, 30))
    assert IQLConfig.from_dict(json.loads(json.dumps(c.to_dict()))) == c


@pytest.mark.parametrize("kw", [
    {"variant": "sac"}, {"steps": 0}, {"eval_every": -1}, {"expectile": 1.0},
    {"tau": 0.0}, {"hidden_dims": ()}, {"keep_paths_at": (5,), "steps": 20, "eval_every": 10},
])
def test_rejects_bad_values(kw):
    with pytest.raises(ValueError):
        IQLConfig(**kw)
