"""Bad dataset files are refused the same way by every consumer: iql.data, the otr CLI and
`env subset` (one line naming the file and the problem, nothing written)."""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from contract import dataset
from env.collect import collect
from env.task import TaskConfig
from infra.cli import InputError
from iql import data as iql_data

Arrays = dict[str, np.ndarray]


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A real (tiny) collected dataset: 2 expert demos and 3 unlabeled trajectories."""
    out = tmp_path_factory.mktemp("data")
    collect(out, seed=0, n_experts=2, n_unlabeled=3, task=TaskConfig(max_steps=12))
    return {"experts": out / "experts.npz", "unlabeled": out / "unlabeled.npz"}


def _arrays(path: Path) -> Arrays:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _set(key: str, make: Callable[[np.ndarray], np.ndarray]) -> Callable[[Arrays], None]:
    def mutate(a: Arrays) -> None:
        a[key] = make(a[key])
    return mutate


def _drop(key: str) -> Callable[[Arrays], None]:
    def mutate(a: Arrays) -> None:
        del a[key]
    return mutate


def _flag(key: str, value: float) -> Callable[[Arrays], None]:
    def mutate(a: Arrays) -> None:
        a[key] = a[key].astype(np.float64)
        a[key][0] = value
    return mutate


def _nan_at(key: str) -> Callable[[Arrays], None]:
    def mutate(a: Arrays) -> None:
        a[key] = a[key].astype(np.float32)
        a[key].flat[1] = np.nan
    return mutate


def _noncontiguous(a: Arrays) -> None:
    ids = a["episode_ids"].copy()
    ids[-1] = 0  # episode 0 appears again at the end
    a["episode_ids"] = ids


# case: (mutation, words the one-line error contains)
CASES: dict[str, tuple[Callable[[Arrays], None], str]] = {
    "missing observations": (_drop("observations"), "lacks field(s) ['observations']"),
    "missing episode_ids": (_drop("episode_ids"), "lacks field(s) ['episode_ids']"),
    "string observations": (_set("observations", lambda x: x.astype(str)), "real numbers"),
    "complex observations": (_set("observations", lambda x: x + 1j), "real numbers"),
    "string episode_ids": (_set("episode_ids", lambda x: x.astype(str)), "integers"),
    "nan observations": (_nan_at("observations"), "non-finite"),
    "inf next_observations": (_set("next_observations", lambda x: x + np.inf), "non-finite"),
    "nan env_rewards": (_nan_at("env_rewards"), "non-finite"),
    "terminals of 2": (_flag("terminals", 2), "0 or 1"),
    "fractional terminals": (_flag("terminals", 0.5), "0 or 1"),
    "negative timeouts": (_flag("timeouts", -1), "0 or 1"),
    "non-contiguous episode_ids": (_noncontiguous, "not contiguous"),
    "short actions": (_set("actions", lambda x: x[:-1]), "'actions' has shape"),
    "short episode_ids": (_set("episode_ids", lambda x: x[:-1]), "'episode_ids' has shape"),
    "per-episode seeds of wrong length": (_set("episode_seeds", lambda x: x[:-1]),
                                          "'episode_seeds' has shape"),
    "next_observations of another width": (_set("next_observations", lambda x: x[:, :-1]),
                                           "next_observations"),
    "zero transitions": (lambda a: a.update({k: v[:0] for k, v in a.items()}), "zero-length"),
    "unknown string key": (lambda a: a.update(note=np.array(["x"] * 3)), "'note'"),
    "actions beyond the range": (_set("actions", lambda x: x * 1.5 + 0.2),
                                 "outside [-1, 1], the schema's range"),
}


def _write_bad(tmp_path: Path, source: Path, case: str) -> Path:
    arrays = _arrays(source)
    CASES[case][0](arrays)
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    return path


def _not_npz(tmp_path: Path, kind: str) -> Path:
    path = tmp_path / "bad.npz"
    if kind == "npy renamed npz":
        np.save(tmp_path / "x.npy", np.zeros((4, 3), np.float32))
        (tmp_path / "x.npy").rename(path)
    elif kind == "text":
        path.write_text("observations,actions\n1,2\n")
    elif kind == "truncated zip":
        data = (tmp_path / "full.npz")
        np.savez(data, observations=np.zeros((50, 4)), episode_ids=np.zeros(50, np.int64))
        path.write_bytes(data.read_bytes()[:-40])
    else:  # object array: readable only with pickles, which are refused
        np.savez(path, observations=np.array([{"a": 1}] * 3, dtype=object),
                 episode_ids=np.zeros(3, np.int64))
    return path


NOT_NPZ = ("npy renamed npz", "text", "truncated zip", "object array")


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


# --- iql.data ---------------------------------------------------------------------------


@pytest.mark.parametrize("case", sorted(CASES))
def test_iql_loader_refuses(good: dict[str, Path], tmp_path: Path, case: str) -> None:
    path = _write_bad(tmp_path, good["unlabeled"], case)
    with pytest.raises(ValueError) as info:
        iql_data.load_npz(path, "true")
    message = str(info.value)
    assert CASES[case][1] in message and str(path) in message and "\n" not in message


@pytest.mark.parametrize("kind", NOT_NPZ)
def test_iql_loader_refuses_non_npz(tmp_path: Path, kind: str) -> None:
    path = _not_npz(tmp_path, kind)
    with pytest.raises(ValueError, match="cannot read") as info:
        iql_data.load_npz(path, "none")
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_iql_masks_and_scale_come_from_checked_data(good: dict[str, Path]) -> None:
    data = iql_data.load_dataset(good["unlabeled"], "true", 1000.0)
    assert set(np.unique(data.masks)) <= {0.0, 1.0}
    assert np.isfinite(data.reward_scale) and data.reward_scale > 0


# --- otr CLI ----------------------------------------------------------------------------


def _otr(good: dict[str, Path], dataset_path: Path, out: Path, experts: Path | None = None,
         ) -> int:
    from otr import cli

    return cli.main(["label", "--experts", str(experts or good["experts"]),
                     "--dataset", str(dataset_path), "--out", str(out)])


@pytest.mark.parametrize("case", sorted(CASES))
def test_otr_cli_refuses(good: dict[str, Path], tmp_path: Path, capsys, case: str) -> None:
    path = _write_bad(tmp_path, good["unlabeled"], case)
    out = tmp_path / "labels.npz"
    assert _otr(good, path, out) == 1
    line = _one_line_error(capsys)
    assert CASES[case][1] in line and str(path) in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz"]


@pytest.mark.parametrize("kind", NOT_NPZ)
def test_otr_cli_refuses_non_npz_experts(good: dict[str, Path], tmp_path: Path, capsys,
                                         kind: str) -> None:
    path = _not_npz(tmp_path, kind)
    out = tmp_path / "labels.npz"
    assert _otr(good, good["unlabeled"], out, experts=path) == 1
    line = _one_line_error(capsys)
    assert "experts" in line and "cannot read" in line
    assert not out.exists() and not out.with_suffix(".json").exists()


# --- env subset -------------------------------------------------------------------------


def _subset(data: Path, out: Path, best: int = 1) -> int:
    from env.cli import main

    return main(["subset", "--data", str(data), "--best", str(best), "--out", str(out)])


@pytest.mark.parametrize("case", sorted(CASES))
def test_subset_refuses(good: dict[str, Path], tmp_path: Path, capsys, case: str) -> None:
    path = _write_bad(tmp_path, good["unlabeled"], case)
    assert _subset(path, tmp_path / "best.npz") == 1
    line = _one_line_error(capsys)
    assert CASES[case][1] in line and str(path) in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz"]


@pytest.mark.parametrize("kind", NOT_NPZ)
def test_subset_refuses_non_npz(tmp_path: Path, capsys, kind: str) -> None:
    path = _not_npz(tmp_path, kind)
    assert _subset(path, tmp_path / "best.npz") == 1
    assert "cannot read" in _one_line_error(capsys)
    assert not (tmp_path / "best.npz").exists()


def test_subset_keeps_per_episode_keys_aligned(good: dict[str, Path], tmp_path: Path) -> None:
    full = dataset.load(good["unlabeled"])
    assert _subset(good["unlabeled"], tmp_path / "best.npz", best=2) == 0
    best = dataset.load(tmp_path / "best.npz", require=("episode_seeds",))
    returns = np.bincount(full["episode_ids"], weights=full["env_rewards"])
    keep = np.sort(np.argsort(-returns, kind="stable")[:2])
    np.testing.assert_array_equal(best["episode_seeds"], full["episode_seeds"][keep])
    np.testing.assert_array_equal(np.unique(best["episode_ids"]), [0, 1])


# --- the schema itself ------------------------------------------------------------------


def test_one_schema_declares_every_written_key(good: dict[str, Path]) -> None:
    for path in good.values():
        assert set(_arrays(path)) <= set(dataset.SCHEMA)
    assert set(dataset.TRANSITION_KEYS) <= set(dataset.STEP_KEYS)
    assert {"episode_seeds", "expert_index"} <= set(dataset.EPISODE_KEYS)


def test_flags_may_be_numbers_of_zero_and_one(good: dict[str, Path], tmp_path: Path) -> None:
    arrays = _arrays(good["unlabeled"])
    arrays["terminals"] = arrays["terminals"].astype(np.float32)
    np.savez(tmp_path / "ok.npz", **arrays)
    assert iql_data.load_npz(tmp_path / "ok.npz", "none")["terminals"].dtype == np.float32


def test_a_dataset_of_other_dimensions_is_refused_before_anything_is_written(tmp_path, capsys):
    """Observations of 7 dimensions for a task that evaluates with 15: one line naming the
    dataset, and no run folder (so the corrected rerun is not refused)."""
    from iql.cli import main as iql_main
    from tests.iql.helpers import synthetic_arrays, write_npz

    dataset = write_npz(tmp_path / "d.npz", synthetic_arrays(n_episodes=2, length=3, obs_dim=7))
    out = tmp_path / "out"
    code = iql_main(["train", "--dataset", str(dataset), "--seeds", "0", "--steps", "20",
                     "--eval-every", "10", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "observations of 7 and actions of 3 dimensions" in err
    assert str(dataset) in err and not out.exists()



def _labelled_copy(good: dict[str, Path], folder: Path, constant: bool) -> tuple[Path, Path]:
    """The tiny dataset copied into `folder` and labelled there (OTR or a constant)."""
    import shutil

    from env import cli as env_cli
    from otr import cli as otr_cli

    folder.mkdir()
    for part in ("experts", "unlabeled"):
        for suffix in (".npz", ".json"):
            shutil.copy(good[part].with_suffix(suffix), folder / f"{part}{suffix}")
    unlabeled, labels = folder / "unlabeled.npz", folder / "labels.npz"
    if constant:
        code = env_cli.main(["relabel", "--data", str(unlabeled), "--constant", "1",
                             "--out", str(labels)])
    else:
        code = otr_cli.main(["label", "--experts", str(folder / "experts.npz"), "--dataset",
                             str(unlabeled), "--out", str(labels)])
    assert code == 0
    return unlabeled, labels


@pytest.mark.parametrize("constant", [False, True], ids=["otr", "constant"])
def test_labels_of_re_collected_data_are_refused(good, tmp_path, constant):
    """Labels record their inputs by hash: replacing the data they were made from (another
    collection in its place) makes every reader of the labels refuse them in one line."""
    unlabeled, labels = _labelled_copy(good, tmp_path / "d", constant)
    dataset.load(labels, name="--dataset")  # as made: fine
    other = tmp_path / "other"
    collect(other, seed=1, n_experts=2, n_unlabeled=3, task=TaskConfig(max_steps=12))
    for suffix in (".npz", ".json"):
        (other / f"unlabeled{suffix}").replace(unlabeled.with_suffix(suffix))
    with pytest.raises(InputError, match="has changed since") as error:
        dataset.load(labels, name="--dataset")
    assert str(unlabeled) in str(error.value) and "\n" not in str(error.value)


def test_a_resumable_profiles_data_stage_keeps_the_committed_labels(tmp_path):
    """Deleting one committed input reruns its data stage, which must not empty the folder
    holding the committed labels (they are never remade from other data unnoticed)."""
    from pipeline.grid.experiments import load_grid
    from pipeline.grid.profiles import load_profile
    from pipeline.grid.stages import stages

    profile = {**load_profile("tiny"), "resumable": True, "unlabeled": 2}
    once = [s for s in stages(load_grid(), profile) if s.kind in ("data", "subset", "label")]
    assert once and all(s.once and s.clear == () for s in once)
    assert any(s.clear for s in stages(load_grid(), load_profile("tiny")) if s.kind == "data")


@pytest.mark.slow
def test_a_rerun_data_stage_writes_beside_the_committed_labels(tmp_path):
    """The same, end to end: the data stage, rerun for its deleted file, keeps the labels."""
    from pipeline.grid.experiments import load_grid
    from pipeline.grid.profiles import load_profile
    from pipeline.grid.stages import stages
    from pipeline.run.stage import execute

    profile = {**load_profile("tiny"), "resumable": True, "unlabeled": 2}
    data = next(s for s in stages(load_grid(), profile) if s.kind == "data")
    assert execute(data, root=tmp_path, stdout=subprocess.DEVNULL) == 0
    folder = tmp_path / Path(data.targets[0]).parent
    committed = folder / "labels-otr10.npz"
    committed.write_bytes(b"committed labels")
    (folder / "unlabeled.npz").unlink()
    assert execute(data, root=tmp_path, stdout=subprocess.DEVNULL) == 0
    assert (folder / "unlabeled.npz").is_file() and committed.read_bytes() == b"committed labels"
