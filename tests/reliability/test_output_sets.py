"""Multi-file outputs are placed as one set: a process killed between two files leaves a
set that readers refuse, never a silently mixed one (env collect, otr label, env subset)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from contract import dataset
from env.collect import collect
from env.task import TaskConfig
from infra import fileset
from infra.cli import InputError
from iql import data as iql_data

TASK = TaskConfig(max_steps=10)
SET_FILES = ("experts.json", "experts.npz", "unlabeled.json", "unlabeled.npz")


class Killed(BaseException):
    """Stands for SIGKILL: not an Exception, so no handler on the way catches it."""


def _kill_after(monkeypatch: pytest.MonkeyPatch, placed: int) -> list[str]:
    """Let `placed` files of the next set reach their place, then kill the writer."""
    done: list[str] = []
    real = os.replace

    def replace(src: str | Path, dst: str | Path) -> None:
        if len(done) == placed:
            raise Killed
        real(src, dst)
        done.append(Path(dst).name)

    monkeypatch.setattr(fileset.os, "replace", replace)
    return done


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in SET_FILES if (folder / name).exists()}


def _read(path: Path) -> dict[str, np.ndarray] | str:
    try:
        return dataset.load(path)
    except InputError as error:
        return str(error)


@pytest.mark.parametrize("placed", [1, 2, 3])
def test_collect_killed_between_files(tmp_path: Path, monkeypatch, placed: int) -> None:
    collect(tmp_path, seed=0, n_experts=1, n_unlabeled=2, task=TASK)
    old = _snapshot(tmp_path)
    done = _kill_after(monkeypatch, placed)
    with pytest.raises(Killed):
        collect(tmp_path, seed=1, n_experts=1, n_unlabeled=2, task=TASK)
    monkeypatch.undo()
    assert len(done) == placed and _snapshot(tmp_path) != old  # a mixed set on disk
    for name in ("experts.npz", "unlabeled.npz"):
        result = _read(tmp_path / name)
        if isinstance(result, str):
            assert "inconsistent file set" in result and "regenerate" in result, result
            assert "\n" not in result
        else:  # readable only if untouched, together with all of its old set
            assert (tmp_path / name).read_bytes() == old[name]
    for reader in (lambda p: iql_data.load_npz(p, "true"),):
        with pytest.raises(ValueError, match="inconsistent file set"):
            reader(tmp_path / "experts.npz")


def test_collect_killed_on_first_write_leaves_no_readable_half(tmp_path: Path,
                                                               monkeypatch) -> None:
    _kill_after(monkeypatch, 3)  # both sidecars and experts.npz placed, unlabeled.npz not
    with pytest.raises(Killed):
        collect(tmp_path, seed=0, n_experts=1, n_unlabeled=2, task=TASK)
    monkeypatch.undo()
    assert "unlabeled.npz is missing" in _read(tmp_path / "experts.npz")
    assert "not found" in _read(tmp_path / "unlabeled.npz")


def test_collect_then_complete_rewrite_reads_again(tmp_path: Path, monkeypatch) -> None:
    collect(tmp_path, seed=0, n_experts=1, n_unlabeled=2, task=TASK)
    _kill_after(monkeypatch, 1)
    with pytest.raises(Killed):
        collect(tmp_path, seed=1, n_experts=1, n_unlabeled=2, task=TASK)
    monkeypatch.undo()
    collect(tmp_path, seed=1, n_experts=1, n_unlabeled=2, task=TASK)  # regenerated
    for name in ("experts.npz", "unlabeled.npz"):
        assert not isinstance(_read(tmp_path / name), str)
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_changed_member_is_refused(tmp_path: Path) -> None:
    collect(tmp_path, seed=0, n_experts=1, n_unlabeled=2, task=TASK)
    other = tmp_path / "other"
    collect(other, seed=1, n_experts=1, n_unlabeled=2, task=TASK)
    mine = (tmp_path / "unlabeled.npz").read_bytes()
    (tmp_path / "unlabeled.npz").write_bytes((other / "unlabeled.npz").read_bytes())
    for name in ("experts.npz", "unlabeled.npz"):
        assert "unlabeled.npz is not the file its set recorded" in _read(tmp_path / name)
    (tmp_path / "unlabeled.npz").write_bytes(mine)
    (tmp_path / "unlabeled.json").write_bytes((other / "unlabeled.json").read_bytes())
    assert "unlabeled.json belongs to another set" in _read(tmp_path / "experts.npz")
    assert "describes other files" not in _read(tmp_path / "unlabeled.npz")
    assert "inconsistent file set" in _read(tmp_path / "unlabeled.npz")


def test_files_without_a_manifest_are_read_alone(tmp_path: Path) -> None:
    collect(tmp_path, seed=0, n_experts=1, n_unlabeled=2, task=TASK)
    with np.load(tmp_path / "experts.npz") as data:
        np.savez(tmp_path / "plain.npz", **{k: data[k] for k in data.files})
    assert not isinstance(_read(tmp_path / "plain.npz"), str)
    (tmp_path / "plain.json").write_text('{"note": "written before manifests"}\n')
    assert not isinstance(_read(tmp_path / "plain.npz"), str)


def _label(experts: Path, data: Path, out: Path, *extra: str) -> int:
    from otr import cli

    return cli.main(["label", "--experts", str(experts), "--dataset", str(data),
                     "--out", str(out), "--pad-multiple", "16", *extra])


def test_otr_label_killed_between_sidecar_and_npz(tmp_path: Path, monkeypatch) -> None:
    collect(tmp_path, seed=0, n_experts=1, n_unlabeled=2, task=TASK)
    experts, data, out = tmp_path / "experts.npz", tmp_path / "unlabeled.npz", tmp_path / "L.npz"
    assert _label(experts, data, out) == 0
    old = iql_data.load_npz(out, "labels")["rewards"]
    _kill_after(monkeypatch, 1)  # the new L.json is placed, the old L.npz stays
    with pytest.raises(Killed):
        _label(experts, data, out, "--alpha", "2")
    monkeypatch.undo()
    with pytest.raises(ValueError, match="inconsistent file set") as info:
        iql_data.load_npz(out, "labels")
    assert str(out) in str(info.value)
    assert _label(experts, data, out, "--alpha", "2") == 0  # regenerated: readable again
    np.testing.assert_allclose(iql_data.load_npz(out, "labels")["rewards"], old * 2 / 5, rtol=1e-5)


def test_subset_output_is_a_set_too(tmp_path: Path, monkeypatch, capsys) -> None:
    from env.cli import main

    collect(tmp_path, seed=0, n_experts=1, n_unlabeled=3, task=TASK)
    best = tmp_path / "best.npz"
    args = ["subset", "--data", str(tmp_path / "unlabeled.npz"), "--out", str(best), "--best"]
    assert main([*args, "1"]) == 0
    _kill_after(monkeypatch, 1)
    with pytest.raises(Killed):
        main([*args, "2"])
    monkeypatch.undo()
    assert "inconsistent file set" in _read(best)
    assert main(["subset", "--data", str(best), "--out", str(tmp_path / "b2.npz"),
                 "--best", "1"]) == 1
    assert "inconsistent file set" in capsys.readouterr().err
    assert not (tmp_path / "b2.npz").exists()


def _disk_full(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every fsync fails as a full disk does (the error names no file)."""
    import errno

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)


def test_a_full_disk_names_the_file_it_was_writing(tmp_path: Path, monkeypatch) -> None:
    from infra.atomic import save_json
    from infra.jsonl import append_jsonl

    _disk_full(monkeypatch)
    for write, path in ((lambda p: save_json(p, {"a": 1}), tmp_path / "a.json"),
                        (lambda p: append_jsonl(p, [{"a": 1}]), tmp_path / "r.jsonl"),
                        (lambda p: fileset.write_set({p: (fileset.npz_writer(
                            {"x": np.zeros(2)}), {})}), tmp_path / "s.npz")):
        with pytest.raises(OSError, match="No space left on device") as error:
            write(path)
        assert str(path) in str(error.value)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_full_disk_is_one_line_from_a_command(tmp_path: Path, monkeypatch, capsys) -> None:
    from env import cli as env_cli

    collect(tmp_path, seed=0, n_experts=1, n_unlabeled=2, task=TASK)
    out = tmp_path / "labels.npz"
    _disk_full(monkeypatch)
    assert env_cli.main(["relabel", "--data", str(tmp_path / "unlabeled.npz"), "--constant",
                         "1", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "No space left" in err, err
    assert "labels" in err and not out.exists()
