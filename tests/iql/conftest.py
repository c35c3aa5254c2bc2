"""Fixtures for the IQL tests."""

from __future__ import annotations

import pytest

from tests.iql.helpers import synthetic_arrays, write_npz


@pytest.fixture
def dataset_path(tmp_path):
    return write_npz(tmp_path / "labelled.npz", synthetic_arrays())
