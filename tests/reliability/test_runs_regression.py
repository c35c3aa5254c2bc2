"""Records of tiny IQL, true-reward, BC, SAC and DDPG runs equal those the code wrote before
the shared run lifecycle (tests/reliability/data/reference_records.json): same seeds and
settings, same returns and lengths. Exact on the machine that wrote them; elsewhere floats
may differ in their last digits, so returns and losses are compared to 1e-5."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from baselines.sb3_runs import train_run
from infra.jsonl import read_jsonl
from infra.machine import cpu_model
from iql import data as data_mod
from iql import train
from tests.baselines.conftest import TINY_HP, TINY_RUN
from tests.iql.helpers import fake_backend, synthetic_arrays, tiny_config, train_tiny

REFERENCE = json.loads((Path(__file__).parent / "data" / "reference_records.json").read_text())
EXACT = REFERENCE["cpu"] == cpu_model()


def _strip(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")} for r in records]


def _same(ours: list[dict], reference: list[dict]) -> None:
    if EXACT:
        assert ours == reference
        return
    assert len(ours) == len(reference)
    for a, b in zip(ours, reference, strict=True):
        assert set(a) == set(b)
        for key in a:
            if key in ("returns", "normalized_returns"):
                np.testing.assert_allclose(a[key], b[key], rtol=1e-5)
            elif key == "losses":
                assert set(a[key]) == set(b[key])
                for name in a[key]:
                    np.testing.assert_allclose(a[key][name], b[key][name], rtol=1e-5)
            else:
                assert a[key] == b[key], key


@pytest.mark.parametrize("learner, rewards", [("iql", "labels"), ("iql", "true"), ("bc", "none")])
def test_offline_records_are_unchanged(tmp_path, learner, rewards):
    data = data_mod.prepare(synthetic_arrays(), rewards, 1000.0)
    train_tiny(tiny_config(learner=learner, rewards=rewards), data, [0, 1], tmp_path,
               fake_backend(), progress=False)
    _same(_strip(train.read_records(tmp_path)), REFERENCE["records"][f"{learner}/{rewards}"])


@pytest.mark.parametrize("method", ["sac", "ddpg"])
def test_sb3_records_are_unchanged(tmp_path, method):
    train_run(method, 0, TINY_RUN, tmp_path, TINY_HP[method], progress=lambda line: None)
    ours = _strip(read_jsonl(tmp_path / method / "seed0.jsonl"))
    _same(ours, REFERENCE["records"][f"sb3/{method}"])
