"""The env and otr command lines check arguments and outputs before any work: one line on
stderr, exit status 2 (bad argument) or 1 (unwritable output, no render device), nothing
written. `env record --policy random` replays the evaluated random episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import env.collect
import env.record
from env.cli import main as env_main
from env.collect import collect
from env.task import TaskConfig
from otr import cli as otr_cli
from otr import io as otr_io


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("data")
    collect(out, seed=0, n_experts=1, n_unlabeled=2, task=TaskConfig(max_steps=10))
    return out


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a command starts its work (rollouts, labelling, recording)."""

    def started(*args: object, **kwargs: object) -> None:
        raise AssertionError("the command started working before checking its arguments")

    monkeypatch.setattr(env.collect, "collect", started)
    monkeypatch.setattr(env.collect, "best_episodes", started)
    monkeypatch.setattr(env.record, "record_episode", started)
    monkeypatch.setattr(otr_io, "load_npz", started)


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


BAD_ENV_ARGS = [
    (["collect", "--out", "OUT", "--experts", "1001"], "episode count must be in [1, 1000]"),
    (["collect", "--out", "OUT", "--experts", "10" * 20], "episode count"),
    (["collect", "--out", "OUT", "--unlabeled", "0"], "episode count"),
    (["collect", "--out", "OUT", "--seed", "1000"], "seed must be in [0, 999]"),
    (["collect", "--out", "OUT", "--seed", "-1"], "seed"),
    (["subset", "--data", "DATA", "--best", "0", "--out", "OUT/b.npz"], "--best"),
    (["subset", "--data", "DATA", "--best", "1", "--out", "OUT/b.txt"], ".npz"),
    (["subset", "--data", "DATA", "--best", "1", "--out", "DATA"], "overwrite the input"),
    (["record", "--out", "OUT/e.rrd", "--image-size", "100000"], "--image-size"),
    (["record", "--out", "OUT/e.rrd", "--episode-seed", str(2**40)], "--episode-seed"),
    (["record", "--out", "OUT/e.rrd", "--eval-episode", "5", "--eval-episodes", "3"],
     "not one of the 3 evaluation episodes"),
    (["record", "--out", "OUT/e.rrd", "--eval-episodes", "1001"], "episode count"),
    (["record", "--out", "OUT/e.rrd", "--episode-seed", "4", "--eval-episodes", "3"],
     "excludes"),
    (["record", "--out", "OUT/e.txt"], ".rrd"),
]


@pytest.mark.parametrize("argv,needle", BAD_ENV_ARGS)
def test_env_bad_arguments(data: Path, tmp_path: Path, capsys, no_work, argv, needle) -> None:
    out = tmp_path / "out"
    argv = [a.replace("OUT", str(out)).replace("DATA", str(data / "unlabeled.npz"))
            for a in argv]
    before = _files(data)
    assert env_main(argv) == 2
    assert needle in _one_line(capsys)
    assert not out.exists() and _files(data) == before


def _unwritable(tmp_path: Path) -> dict[str, Path]:
    (tmp_path / "file.txt").write_text("a file, not a folder")
    return {"read-only folder": Path("/sys/activetrack-test"),
            "in /proc": Path("/proc/x/activetrack"),
            "file as folder": tmp_path / "file.txt" / "sub"}


UNWRITABLE = ["read-only folder", "in /proc", "file as folder"]


@pytest.mark.parametrize("where", UNWRITABLE)
@pytest.mark.parametrize("command", ["collect", "subset", "record"])
def test_env_unwritable_output(data: Path, tmp_path: Path, capsys, no_work, where: str,
                               command: str) -> None:
    folder = _unwritable(tmp_path)[where]
    argv = {
        "collect": ["collect", "--out", str(folder)],
        "subset": ["subset", "--data", str(data / "unlabeled.npz"), "--best", "1",
                   "--out", str(folder / "best.npz")],
        "record": ["record", "--out", str(folder / "e.rrd")],
    }[command]
    assert env_main(argv) == 1
    line = _one_line(capsys)
    assert str(folder) in line or "not a directory" in line
    assert not folder.exists() and _files(tmp_path) == ["file.txt"]


def test_env_output_that_is_a_folder(data: Path, tmp_path: Path, capsys, no_work) -> None:
    (tmp_path / "best.npz").mkdir()
    assert env_main(["subset", "--data", str(data / "unlabeled.npz"), "--best", "1",
                     "--out", str(tmp_path / "best.npz")]) == 1
    assert "is a folder" in _one_line(capsys)
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "experts.json").mkdir()
    assert env_main(["collect", "--out", str(tmp_path / "c")]) == 1
    assert "experts.json is a folder" in _one_line(capsys)
    assert _files(tmp_path) == ["best.npz", "c", "c/experts.json"]


BAD_OTR_OPTIONS = [
    (["--iterations", "0"], "--iterations"), (["--iterations", "10000000"], "--iterations"),
    (["--iterations", "x"], "not an integer"), (["--epsilon", "nan"], "finite"),
    (["--epsilon", "inf"], "finite"), (["--epsilon", "0"], "--epsilon"),
    (["--epsilon", "-1"], "--epsilon"), (["--alpha", "inf"], "finite"),
    (["--alpha", "0"], "--alpha"), (["--beta", "nan"], "finite"), (["--beta", "-1"], "--beta"),
    (["--tolerance", "1"], "--tolerance"), (["--tolerance", "0"], "--tolerance"),
    (["--tolerance", "nan"], "finite"), (["--chunk-size", "0"], "--chunk-size"),
    (["--workers", "0"], "--workers"), (["--workers", "1000000"], "--workers"),
    (["--pad-multiple", "0"], "--pad-multiple"), (["--pad-multiple", "1e3"], "not an integer"),
]


def _otr_args(data: Path, out: Path, *extra: str) -> list[str]:
    return ["label", "--experts", str(data / "experts.npz"),
            "--dataset", str(data / "unlabeled.npz"), "--out", str(out), *extra]


@pytest.mark.parametrize("extra,needle", BAD_OTR_OPTIONS)
def test_otr_bad_options(data: Path, tmp_path: Path, capsys, no_work, extra, needle) -> None:
    assert otr_cli.main(_otr_args(data, tmp_path / "L.npz", *extra)) == 2
    assert needle in _one_line(capsys)
    assert _files(tmp_path) == []


def test_otr_bad_paths(data: Path, tmp_path: Path, capsys, no_work) -> None:
    for out, code, needle in ((data / "unlabeled.npz", 2, "would overwrite the input"),
                              (data / "experts.json", 2, ".npz"),
                              (tmp_path / "L.txt", 2, ".npz")):
        assert otr_cli.main(_otr_args(data, out)) == code
        assert needle in _one_line(capsys)
    folders = _unwritable(tmp_path)
    folders["read-only folder"] = folders["read-only folder"].parent  # /sys itself
    for where, needle in (("read-only folder", "cannot be written"),
                          ("in /proc", "cannot be written"), ("file as folder", "is not a folder")):
        assert otr_cli.main(_otr_args(data, folders[where] / "L.npz")) == 1
        assert needle in _one_line(capsys)
    (tmp_path / "L.npz").mkdir()
    (tmp_path / "M.json").mkdir()
    for name, needle in (("L.npz", "--out"), ("M.npz", "sidecar")):
        assert otr_cli.main(_otr_args(data, tmp_path / name)) == 1
        line = _one_line(capsys)
        assert needle in line and "is a folder" in line
    assert _files(tmp_path) == ["L.npz", "M.json", "file.txt"]


def test_otr_unconverged_labels_are_refused(data: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "L.npz"
    assert otr_cli.main(_otr_args(data, out, "--iterations", "1")) == 1
    line = _one_line(capsys)
    assert "did not converge" in line and "nothing written" in line
    assert _files(tmp_path) == []


def test_otr_warns_on_a_loose_solve_and_records_it(data: Path, tmp_path: Path, capsys) -> None:
    import json

    out = tmp_path / "L.npz"
    assert otr_cli.main(_otr_args(data, out, "--iterations", "4")) == 0  # 1e-3 here
    err = capsys.readouterr().err.strip().splitlines()
    side = json.loads(out.with_suffix(".json").read_text())["marginal_error"]
    assert 1e-4 < side["max"] <= 1e-2, side
    assert len(err) == 1 and err[0].startswith("warning: Sinkhorn marginal error")
    assert side["warn_above"] == 1e-4 and side["fail_above"] == 1e-2
    assert otr_cli.main(_otr_args(data, out)) == 0  # the defaults converge: no warning
    assert capsys.readouterr().err == ""
    assert json.loads(out.with_suffix(".json").read_text())["marginal_error"]["max"] < 1e-4


def test_record_without_vulkan_fails_on_one_line(tmp_path: Path, capsys, monkeypatch) -> None:
    import env.scene

    def no_device(*args: object, **kwargs: object) -> None:
        raise RuntimeError("vk::createInstanceUnique: ErrorIncompatibleDriver\nmore detail")

    monkeypatch.setattr(env.scene, "SceneRenderer", no_device)
    out = tmp_path / "sub" / "e.rrd"
    assert env_main(["record", "--out", str(out), "--image-size", "16"]) == 1
    line = _one_line(capsys)
    assert "Vulkan" in line and "ErrorIncompatibleDriver" in line
    assert _files(tmp_path) == []


class _FakeRenderer:
    def endoscope_rgb(self, sim: object, index: int) -> np.ndarray:
        return np.zeros((8, 8, 3), np.uint8)


@pytest.mark.parametrize("episode", [0, 2])
def test_record_random_replays_the_evaluated_episode(tmp_path: Path, capsys, monkeypatch,
                                                     episode: int) -> None:
    from baselines.reference import reference_record

    monkeypatch.setattr(env.record, "scene_renderer", lambda task, size: _FakeRenderer())
    run_seed, n_episodes = 3, 3
    evaluated = reference_record("random", run_seed, n_episodes, TaskConfig())
    out = tmp_path / "r.rrd"
    assert env_main(["record", "--policy", "random", "--run-seed", str(run_seed),
                     "--eval-episode", str(episode), "--eval-episodes", str(n_episodes),
                     "--image-size", "16", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    length = int(printed.split(": ", 1)[1].split(" steps")[0])
    recorded = float(printed.rsplit("return ", 1)[1])
    assert length == evaluated["lengths"][episode]
    assert recorded == pytest.approx(evaluated["returns"][episode], abs=5e-4)
    assert out.is_file()
    policy = env.record.evaluated_episode_policy("random", TaskConfig(), run_seed, n_episodes,
                                                 episode)
    summary = env.record.record_episode(policy, int(2_000_000 + 1000 * run_seed + episode),
                                        tmp_path / "again.rrd", image_size=16)
    assert summary["return"] == evaluated["returns"][episode]  # the very same episode
