"""The Minari export is one set: a kill at any point leaves either the previous export whole,
the new one whole, or no export (which readers refuse), never one new part beside an old
one; the next export cleans what the kill left."""

from __future__ import annotations

import os

import pytest

from env import minari_export
from env.collect import collect
from env.minari_export import export, family_dir, minari_id
from env.task import TaskConfig

minari = pytest.importorskip("minari")
NAME = "activetrack/spline-low-v1"


@pytest.fixture(scope="module")
def two_datasets(tmp_path_factory):
    """Two collections of the same dataset name, with different seeds."""
    out = []
    for seed in (3, 4):
        data = tmp_path_factory.mktemp(f"data{seed}")
        collect(data, seed=seed, n_experts=2, n_unlabeled=2, task=TaskConfig(trajectory="spline"),
                mixture="low-v1")
        out.append(data)
    return out


def _seeds(root, monkeypatch) -> dict[str, tuple]:
    """What tells the two collections apart, per part as Minari reads it: its step count and
    the sum of every episode's observations."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    out = {}
    for part in ("expert", "unlabeled"):
        dataset = minari.load_dataset(minari_id(NAME, part))
        out[part] = (dataset.total_steps, tuple(round(float(e.observations.sum()), 4)
                                                 for e in dataset.iterate_episodes()))
    return out


class Killed(BaseException):
    pass


@pytest.fixture
def first_exported(two_datasets, tmp_path, monkeypatch):
    """(root, what its first export reads as, the second collection): the first collection
    exported under a fresh root."""
    first, second = two_datasets
    root = tmp_path / "minari"
    export(first, NAME, root)
    return root, _seeds(root, monkeypatch), second


def test_a_kill_between_the_renames_leaves_no_mixed_set(first_exported, monkeypatch):
    root, before, second = first_exported
    real = os.replace
    calls = []

    def replace_then_die(src, dst):
        calls.append(dst)
        if len(calls) == 2:  # the old set is aside, the new one not yet in place
            raise Killed
        real(src, dst)

    monkeypatch.setattr(minari_export.os, "replace", replace_then_die)
    with pytest.raises(Killed):
        export(second, NAME, root)
    monkeypatch.setattr(minari_export.os, "replace", real)
    family = family_dir(root.resolve(), NAME)
    assert not family.exists()  # readers find no dataset: neither part loads
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    with pytest.raises(Exception):  # noqa: B017 - minari's own not-found error
        minari.load_dataset(minari_id(NAME, "expert"))
    export(second, NAME, root)  # cleans what the kill left and places the new set
    after = _seeds(root, monkeypatch)
    assert after["expert"] != before["expert"] and after["unlabeled"] != before["unlabeled"]
    leftovers = [p.name for p in family.parent.iterdir() if p.name.startswith(".")]
    assert leftovers == []


def test_a_kill_while_building_keeps_the_previous_set(first_exported, monkeypatch):
    root, before, second = first_exported
    real = minari.create_dataset_from_buffers
    made = []

    def second_part_dies(**kwargs):
        if made:
            raise Killed
        made.append(kwargs["dataset_id"])
        return real(**kwargs)

    monkeypatch.setattr(minari, "create_dataset_from_buffers", second_part_dies)
    with pytest.raises(Killed):
        export(second, NAME, root)
    assert _seeds(root, monkeypatch) == before  # the previous export, both parts
    family = family_dir(root.resolve(), NAME)
    # a SIGKILL would leave the scratch folder: the next export removes it
    (family.parent / f".{family.name}.build-left").mkdir()
    monkeypatch.setattr(minari, "create_dataset_from_buffers", real)
    export(second, NAME, root)
    assert [p.name for p in family.parent.iterdir() if p.name.startswith(".")] == []


def test_an_old_set_left_aside_alone_is_put_back(two_datasets, tmp_path, monkeypatch):
    first, _ = two_datasets
    root = tmp_path / "minari"
    export(first, NAME, root)
    before = _seeds(root, monkeypatch)
    family = family_dir(root.resolve(), NAME)
    os.replace(family, family.with_name(f".{family.name}.old"))  # killed after the first rename
    minari_export.clean_leftovers(family)
    assert _seeds(root, monkeypatch) == before
