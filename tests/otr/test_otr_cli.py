"""`python -m otr label`: outputs, atomic writes and one-line errors on bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from otr_synth import make_episodes

from otr import cli

ROOT = Path(__file__).resolve().parents[2]
FAST = ["--pad-multiple", "32", "--epsilon", "0.1"]  # converged on these short curves


def _write(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    np.savez(path, **arrays)
    return path


@pytest.fixture
def files(tmp_path: Path, rng: np.random.Generator) -> dict[str, Path]:
    experts = make_episodes(rng, [30, 30, 27], dim=6, max_steps=30)
    dataset = make_episodes(rng, [30, 12, 1, 30, 5], dim=6, max_steps=30)
    return {
        "experts": _write(tmp_path / "E.npz", experts),
        "dataset": _write(tmp_path / "D.npz", dataset),
        "out": tmp_path / "L.npz",
    }


def _args(files: dict[str, Path], *extra: str) -> list[str]:
    return ["label", "--experts", str(files["experts"]), "--dataset", str(files["dataset"]),
            "--out", str(files["out"]), *FAST, *extra]


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


def test_good_run_writes_both_files(files: dict[str, Path], capsys) -> None:
    assert cli.main(_args(files)) == 0
    out, meta = files["out"], files["out"].with_suffix(".json")
    assert out.is_file() and meta.is_file() and _leftovers(out.parent) == []
    with np.load(files["dataset"]) as d, np.load(out) as labelled:
        for key in d.files:  # every input array is kept
            np.testing.assert_array_equal(labelled[key], d[key])
        assert labelled["rewards"].dtype == np.float32
        assert labelled["rewards"].shape == d["observations"].shape[:1]
        assert labelled["expert_index"].dtype == np.int64
        assert labelled["expert_index"].shape == (5,)
        np.testing.assert_array_equal(labelled["episode_index"], np.arange(5))
        assert np.all((labelled["rewards"] > 0) & (labelled["rewards"] <= 5))
    side = json.loads(meta.read_text())
    assert side["config"]["alpha"] == 5.0 and side["config"]["beta"] == 1.0
    assert side["config"]["epsilon"] == 0.1 and side["config"]["iterations"] == 100
    assert side["n_episodes"] == 5 and side["n_experts"] == 3
    assert side["timing_s"]["label"] > 0
    assert side["zero_norm_states"] == {"dataset": 0, "experts": 0}
    for scope in ("per_step", "per_episode_return"):
        corr = side["correlation"][scope]
        assert -1 <= corr["pearson"] <= 1 and -1 <= corr["spearman"] <= 1
    assert "wrote" in capsys.readouterr().out


def test_options_single_expert_and_no_env_rewards(
    files: dict[str, Path], rng: np.random.Generator
) -> None:
    data = make_episodes(rng, [30, 9], dim=6, env_rewards=False)
    data["rewards"] = np.full(len(data["observations"]), np.nan, np.float32)  # never read
    _write(files["dataset"], data)
    _write(files["experts"], make_episodes(rng, [30], dim=6))
    extra = ["--alpha", "2", "--beta", "3", "--use-actions"]
    assert cli.main(_args(files, *extra)) == 0
    side = json.loads(files["out"].with_suffix(".json").read_text())
    assert side["correlation"] is None and side["replaced_keys"] == ["rewards"]
    assert side["config"]["alpha"] == 2.0 and side["config"]["use_actions"] is True
    with np.load(files["out"]) as labelled:
        assert np.all(np.isfinite(labelled["rewards"]))
        assert np.all(labelled["expert_index"] == 0)


def _mutate_dataset(files: dict[str, Path], fn) -> None:
    with np.load(files["dataset"]) as d:
        arrays = {k: d[k] for k in d.files}
    _write(files["dataset"], fn(arrays) or arrays)


def _nan(a: dict) -> None:
    a["observations"][3, 1] = np.nan


def _inf(a: dict) -> None:
    a["observations"][0, 0] = np.inf


def _missing_obs(a: dict) -> None:
    del a["observations"]


def _missing_ids(a: dict) -> None:
    del a["episode_ids"]


def _empty(a: dict) -> dict:
    return {k: v[:0] for k, v in a.items()}


def _dim(a: dict) -> None:
    a["observations"] = a["observations"][:, :5]
    a["next_observations"] = a["next_observations"][:, :5]


def _noncontiguous(a: dict) -> None:
    a["episode_ids"][-1] = 0


def _short_ids(a: dict) -> None:
    a["episode_ids"] = a["episode_ids"][:-1]


BAD_DATASETS = {
    "nan": (_nan, "non-finite"),
    "inf": (_inf, "non-finite"),
    "missing observations": (_missing_obs, "missing key"),
    "missing episode_ids": (_missing_ids, "missing key"),
    "zero length": (_empty, "zero-length"),
    "dimension mismatch": (_dim, "dimension differs"),
    "non-contiguous episodes": (_noncontiguous, "not contiguous"),
    "ids shape": (_short_ids, "episode_ids"),
}


def _assert_failed(code: int, files: dict[str, Path], capsys, needle: str) -> None:
    err = capsys.readouterr().err
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert needle in lines[0], lines[0]
    assert not files["out"].exists() and not files["out"].with_suffix(".json").exists()
    assert _leftovers(files["out"].parent) == []


@pytest.mark.parametrize("case", sorted(BAD_DATASETS))
def test_bad_dataset_fails_cleanly(files: dict[str, Path], capsys, case: str) -> None:
    fn, needle = BAD_DATASETS[case]
    _mutate_dataset(files, fn)
    _assert_failed(cli.main(_args(files)), files, capsys, needle)


def test_bad_expert_file_and_paths(files: dict[str, Path], capsys, tmp_path: Path) -> None:
    (tmp_path / "file.txt").write_text("x")
    for out, needle in ((files["dataset"], "overwrite"), (tmp_path / "L.txt", ".npz"),
                        (tmp_path / "file.txt" / "L.npz", "is not a folder")):
        args = _args(files)
        args[args.index("--out") + 1] = str(out)
        assert cli.main(args) != 0 and needle in capsys.readouterr().err
    assert not (tmp_path / "L.txt").exists() and not (tmp_path / "L.json").exists()
    with np.load(files["experts"]) as e:
        experts = {k: e[k] for k in e.files}
    experts["observations"][5] = np.inf
    _write(files["experts"], experts)
    _assert_failed(cli.main(_args(files)), files, capsys, "experts")
    files["experts"].write_bytes(b"not a zip file")
    _assert_failed(cli.main(_args(files)), files, capsys, "cannot read")
    files["experts"] = tmp_path / "missing.npz"
    _assert_failed(cli.main(_args(files)), files, capsys, "no such file")


@pytest.mark.parametrize(
    "extra,needle",
    [(["--epsilon", "0"], "epsilon"), (["--iterations", "0"], "iterations"),
     (["--cost", "l1"], "invalid choice"), (["--alpha", "x"], "not a number"),
     (["--alpha", "nan"], "finite"), (["--tolerance", "0.5"], "tolerance"),
     (["--workers", "0"], "workers")],
)
def test_bad_options_fail_cleanly(files: dict[str, Path], capsys, extra, needle) -> None:
    _assert_failed(cli.main(_args(files, *extra)), files, capsys, needle)


def test_use_actions_requires_actions(files: dict[str, Path], capsys) -> None:
    _mutate_dataset(files, lambda a: {k: v for k, v in a.items() if k != "actions"})
    _assert_failed(cli.main(_args(files, "--use-actions")), files, capsys, "actions")


def test_failed_write_leaves_nothing_behind(files: dict[str, Path], monkeypatch) -> None:
    files["out"].write_bytes(b"previous result")

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(json, "dump", boom)
    with pytest.raises(RuntimeError):
        cli.main(_args(files))
    assert files["out"].read_bytes() == b"previous result"
    assert not files["out"].with_suffix(".json").exists()
    assert _leftovers(files["out"].parent) == []


def test_failed_npz_write_keeps_the_previous_sidecar(files: dict[str, Path],
                                                     monkeypatch) -> None:
    meta = files["out"].with_suffix(".json")
    meta.write_text("previous sidecar")

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(RuntimeError):
        cli.main(_args(files))
    assert meta.read_text() == "previous sidecar" and not files["out"].exists()
    assert _leftovers(files["out"].parent) == []


def test_module_entry_point(files: dict[str, Path]) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "otr", *_args(files)]
    run = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert files["out"].is_file() and files["out"].with_suffix(".json").is_file()
    assert _leftovers(files["out"].parent) == []


def _name_observations(files: dict[str, Path], names: list[str]) -> None:
    for key in ("experts", "dataset"):
        files[key].with_suffix(".json").write_text(json.dumps({"observation_names": names}))


def test_features_keep_only_the_named_columns(files: dict[str, Path], tmp_path: Path) -> None:
    names = [f"x{i}" for i in range(6)]
    _name_observations(files, names)
    assert cli.main(_args(files, "--features", "x4,x1")) == 0
    restricted = dict(np.load(files["out"]))
    sidecar = json.loads(files["out"].with_suffix(".json").read_text())
    assert sidecar["features"] == ["x4", "x1"]
    # The same labels as a dataset that holds only those columns (in that order).
    sliced = {}
    for key in ("experts", "dataset"):
        arrays = dict(np.load(files[key]))
        for obs in ("observations", "next_observations"):
            if obs in arrays:
                arrays[obs] = arrays[obs][:, [4, 1]]
        sliced[key] = _write(tmp_path / f"sliced-{key}.npz", arrays)
    sliced["out"] = tmp_path / "sliced-L.npz"
    assert cli.main(_args(sliced)) == 0
    np.testing.assert_array_equal(restricted["rewards"], np.load(sliced["out"])["rewards"])


def test_features_need_known_names(files: dict[str, Path], capsys) -> None:
    assert cli.main(_args(files, "--features", "x1")) == 1  # no sidecars: no names
    assert "needs observation names" in capsys.readouterr().err
    _name_observations(files, [f"x{i}" for i in range(6)])
    _assert_failed(cli.main(_args(files, "--features", "x1,nope")), files, capsys,
                   "unknown observation names ['nope']")
    assert cli.main(_args(files, "--features", "x1,x1")) == 2
    assert not files["out"].exists()
