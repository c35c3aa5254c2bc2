"""The run lifecycle of `python -m iql train` and `python -m baselines train`: one writer per
run folder, one-line errors for corrupt files, NaN and huge options refused before anything
is written, divergence stops a run with valid records, and SB3 workers die with their parent.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from baselines import cli as baselines_cli
from baselines.config import RunSettings, SACConfig
from baselines.run_state import RunPaths, check_runs
from baselines.sb3_runs import train_run
from infra.jsonl import read_jsonl
from iql import cli as iql_cli
from iql import train as iql_train
from tests.iql.helpers import fake_backend, synthetic_arrays, write_npz

ROOT = Path(__file__).resolve().parents[2]
HUGE = "1" + "0" * 30


def _one_line(capfd) -> str:
    err = capfd.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err, err
    assert "Traceback" not in err
    return err


@contextmanager
def lock_held_elsewhere(path: Path) -> Iterator[int]:
    """Another process holding the flock on `path`, as a training would; yields its pid."""
    path.parent.mkdir(parents=True, exist_ok=True)
    code = ("import fcntl, os, sys, time\n"
            "fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX)\n"
            "os.ftruncate(fd, 0); os.write(fd, str(os.getpid()).encode())\n"
            "print('locked', flush=True)\n"
            "time.sleep(60)\n")
    holder = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        yield holder.pid
    finally:
        holder.kill()
        holder.wait()


# ------------------------------------------------------------------------------ IQL


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    return write_npz(tmp_path / "d.npz", synthetic_arrays(n_episodes=4, length=10))


@pytest.fixture
def fake_env(monkeypatch):
    """The IQL command line evaluates on the fake 5-step backend of tests/iql/helpers."""
    box = {"backend": fake_backend()}
    monkeypatch.setattr(iql_train, "env_backend", lambda: box["backend"])
    return box


def iql_argv(dataset: Path, out: Path, *extra: str) -> list[str]:
    return ["train", "--dataset", str(dataset), "--seeds", "0-1", "--steps", "20",
            "--eval-every", "10", "--eval-episodes", "2", "--hidden", "16,16", "--batch-size",
            "16", "--updates-per-call", "10", "--keep-paths", "0", "--fast-compile",
            "--no-progress", "--out", str(out), *extra]


def test_iql_second_writer_is_refused(tmp_path, dataset, fake_env, capfd):
    out = tmp_path / "run"
    with lock_held_elsewhere(out / ".lock") as pid:
        assert iql_cli.main(iql_argv(dataset, out)) == 1
        assert _one_line(capfd) == f"error: run folder {out} is in use by pid {pid}"
    assert sorted(p.name for p in out.iterdir()) == [".lock"]
    assert iql_cli.main(iql_argv(dataset, out)) == 0  # free again


def _partial_iql_run(dataset: Path, out: Path, fake_env, capfd) -> None:
    fake_env["backend"] = fake_backend(fail_at_call=3)  # killed in the evaluation at step 20
    assert iql_cli.main(iql_argv(dataset, out)) == 130
    capfd.readouterr()
    fake_env["backend"] = fake_backend()
    assert [r["step"] for r in iql_train.read_records(out)] == [0, 0, 10, 10]


def _garbage(path: Path) -> None:
    path.write_bytes(b"\x00not what it should be{")


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _bad_first_record(path: Path) -> None:
    lines = path.read_text().splitlines(keepends=True)
    path.write_text('{"step": 0, "returns": [NaN]}\n' + "".join(lines[1:]))


@pytest.mark.parametrize("name, damage", [
    ("checkpoint.npz", _garbage),
    ("checkpoint.npz", _truncate),
    ("settings.json", _garbage),
    ("settings.json", _truncate),
    ("results.jsonl", _bad_first_record),
])
def test_iql_corrupt_file_gives_one_line(tmp_path, dataset, fake_env, capfd, name, damage):
    out = tmp_path / "run"
    _partial_iql_run(dataset, out, fake_env, capfd)
    damage(out / name)
    assert iql_cli.main(iql_argv(dataset, out)) == 1
    err = _one_line(capfd)
    assert name in err and "delete the run folder to start afresh" in err, err


@pytest.mark.parametrize("option, value", [
    ("--temperature", "nan"), ("--expectile", "nan"), ("--actor-lr", "inf"),
    ("--discount", "nan"), ("--tau", "-inf"), ("--max-weight", "nan"),
    ("--reward-scale", "inf"), ("--init-gain", "nan"), ("--log-std-min", "nan"),
])
def test_iql_non_finite_hyperparameters_refused(tmp_path, dataset, capfd, option, value):
    out = tmp_path / "run"
    assert iql_cli.main([*iql_argv(dataset, out), option, value]) == 2
    assert option in _one_line(capfd)
    assert not out.exists()


@pytest.mark.parametrize("option", ["--steps", "--eval-every", "--updates-per-call"])
def test_iql_huge_counts_refused(tmp_path, dataset, capfd, option):
    out = tmp_path / "run"
    assert iql_cli.main([*iql_argv(dataset, out), option, HUGE]) == 2
    assert f"{option} must be in [1, 1e+09]" in _one_line(capfd)
    assert not out.exists()


def test_iql_divergence_stops_with_valid_records(tmp_path, fake_env, capfd):
    arrays = synthetic_arrays(n_episodes=4, length=10)
    for key in ("observations", "next_observations"):
        arrays[key] = arrays[key] * np.float32(1e30)  # finite, but overflows the networks
    dataset = write_npz(tmp_path / "huge.npz", arrays)
    out = tmp_path / "run"
    assert iql_cli.main(iql_argv(dataset, out)) == 1
    err = _one_line(capfd)
    assert "training diverged by step 10: non-finite losses" in err, err
    records = read_jsonl(out / "results.jsonl")  # strict JSON: no NaN tokens
    assert [r["step"] for r in records] == [0, 0]


# ------------------------------------------------------------------------------ SB3

SB3_RUN = RunSettings(steps=40, eval_every=20, eval_episodes=2, max_episode_steps=20)
SB3_HP = SACConfig(learning_starts=10, net_arch=(16, 16), batch_size=16)


def sb3_argv(out: Path, *extra: str, method: str = "sac") -> list[str]:
    return ["train", method, "--seeds", "0", "--steps", "40", "--eval-every", "20",
            "--eval-episodes", "2", "--max-episode-steps", "20", "--learning-starts", "10",
            "--net-arch", "16,16", "--batch-size", "16", "--workers", "1", "--out", str(out),
            *extra]


class Stop(Exception):
    pass


def _stop_at(step: int):
    def hook(done: int) -> None:
        if done == step:
            raise Stop

    return hook


def _partial_sb3_run(out: Path) -> RunPaths:
    with pytest.raises(Stop):
        train_run("sac", 0, SB3_RUN, out, SB3_HP, progress=lambda line: None,
                  on_checkpoint=_stop_at(20))
    assert check_runs("sac", [0], SB3_RUN, out, SB3_HP) == {0: "partial"}
    return RunPaths.of(out, "sac", 0)


def test_sb3_second_writer_is_refused(tmp_path, capfd):
    out = tmp_path / "out"
    with lock_held_elsewhere(out / "sac" / ".lock") as pid:
        assert baselines_cli.main(sb3_argv(out)) == 1
        assert _one_line(capfd) == f"error: run folder {out / 'sac'} is in use by pid {pid}"
    assert not (out / "sac" / "seed0.jsonl").exists()
    with lock_held_elsewhere(out / "sac" / ".seed0.lock") as pid:  # one seed's process
        with pytest.raises(Exception, match=f"in use by pid {pid}"):
            train_run("sac", 0, SB3_RUN, out, SB3_HP, progress=lambda line: None)
    assert not (out / "sac" / "seed0.jsonl").exists()


def _model_zip(paths: RunPaths) -> Path:
    (model,) = paths.checkpoints.glob("*.model.zip")
    return model


@pytest.mark.parametrize("which, damage", [
    ("state", _garbage),
    ("model", _garbage),
    ("model", _truncate),
    ("training", _garbage),
    ("training", _truncate),
    ("arrays", _garbage),
    ("arrays", _truncate),
    ("records", _bad_first_record),
    ("settings", _truncate),
])
def test_sb3_corrupt_file_gives_one_line(tmp_path, capfd, which, damage):
    out = tmp_path / "out"
    paths = _partial_sb3_run(out)
    (training,) = paths.checkpoints.glob("*.training.json")
    (arrays,) = paths.checkpoints.glob("*.training.npz")
    target = {"state": paths.checkpoints / "state.json", "model": _model_zip(paths),
              "training": training, "arrays": arrays,
              "records": paths.records, "settings": paths.settings}[which]
    damage(target)
    assert baselines_cli.main(sb3_argv(out)) == 1
    err = _one_line(capfd)
    assert target.name in err and "delete the run folder to start afresh" in err, err


class _Payload:
    """A pickle that, when loaded, creates the file it names."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_sb3_checkpoints_hold_no_pickle(tmp_path):
    paths = _partial_sb3_run(tmp_path / "out")
    names = sorted(p.name.split(".", 1)[1] for p in paths.checkpoints.iterdir()
                   if p.name != "state.json")
    assert names == ["model.zip", "training.json", "training.npz"]
    with np.load(next(paths.checkpoints.glob("*.training.npz")), allow_pickle=False) as f:
        assert all(f[name].dtype != object for name in f.files)


def test_sb3_resume_never_unpickles_the_model_archive(tmp_path, capfd):
    """The archive's `data` part is SB3's cloudpickle; a resume reads only its tensors."""
    import base64
    import pickle
    import zipfile

    out = tmp_path / "out"
    paths = _partial_sb3_run(out)
    marker = tmp_path / "payload-ran"
    model = _model_zip(paths)
    spoiled = tmp_path / "spoiled.zip"
    payload = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    with zipfile.ZipFile(model) as source, zipfile.ZipFile(spoiled, "w") as target:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename == "data":
                tree = json.loads(data)
                tree["policy_class"] = {":type:": "x", ":serialized:": payload}
                data = json.dumps(tree).encode()
            target.writestr(item, data)
    spoiled.replace(model)
    assert baselines_cli.main(sb3_argv(out)) == 0
    assert not marker.exists()
    assert [r["step"] for r in read_jsonl(paths.records)] == [0, 20, 40]


@pytest.mark.parametrize("part", ["replay.pkl", "extra.pkl"])
def test_sb3_pickled_checkpoint_is_refused_unread(tmp_path, capfd, part):
    import pickle

    out = tmp_path / "out"
    paths = _partial_sb3_run(out)
    marker = tmp_path / "payload-ran"
    tag = _model_zip(paths).name.split(".")[0]
    (paths.checkpoints / f"{tag}.{part}").write_bytes(pickle.dumps(_Payload(marker)))
    assert baselines_cli.main(sb3_argv(out)) == 1
    err = _one_line(capfd)
    assert part in err and "never loaded" in err, err
    assert not marker.exists()


def test_sb3_training_arrays_with_objects_are_refused_unread(tmp_path, capfd):
    out = tmp_path / "out"
    paths = _partial_sb3_run(out)
    marker = tmp_path / "payload-ran"
    (arrays,) = paths.checkpoints.glob("*.training.npz")
    with np.load(arrays, allow_pickle=False) as f:
        content = {name: f[name] for name in f.files}
    content["rng.torch"] = np.array([_Payload(marker)], dtype=object)
    with arrays.open("wb") as handle:
        np.savez(handle, **content)
    assert baselines_cli.main(sb3_argv(out)) == 1
    assert arrays.name in _one_line(capfd)
    assert not marker.exists()


@pytest.mark.parametrize("method, option, value", [
    ("sac", "--learning-rate", "nan"), ("sac", "--tau", "inf"), ("sac", "--gamma", "nan"),
    ("sac", "--ent-coef", "nan"), ("sac", "--ent-coef", "auto_inf"),
    ("sac", "--target-entropy", "-inf"), ("ddpg", "--action-noise-sigma", "nan"),
    ("ddpg", "--learning-rate", "-inf"),
])
def test_sb3_non_finite_hyperparameters_refused(tmp_path, capfd, method, option, value):
    out = tmp_path / "out"
    assert baselines_cli.main(sb3_argv(out, option, value, method=method)) == 2
    assert option.lstrip("-").replace("-", "_") in _one_line(capfd).replace("-", "_")
    assert not out.exists()


@pytest.mark.parametrize("option", ["--steps", "--eval-every", "--buffer-size"])
def test_sb3_huge_counts_refused(tmp_path, capfd, option):
    out = tmp_path / "out"
    assert baselines_cli.main(sb3_argv(out, option, HUGE)) == 2
    assert f"{option} must be in [1, 1e+09]" in _one_line(capfd)
    assert not out.exists()


def _children(pid: int) -> list[int]:
    """Worker processes (multiprocessing spawn, not its resource tracker) whose parent is pid."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and "spawn_main" in cmdline and "resource_tracker" not in cmdline:
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sb3_workers_die_with_their_parent_and_runs_resume(tmp_path):
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "baselines", "train", "sac", "--seeds", "0-1",
            "--steps", "400", "--eval-every", "200", "--eval-episodes", "1",
            "--max-episode-steps", "20", "--learning-starts", "10", "--net-arch", "8",
            "--batch-size", "8", "--workers", "2", "--out", str(out)]
    parent = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    records = [out / "sac" / f"seed{s}.jsonl" for s in (0, 1)]
    deadline = time.monotonic() + 60
    while not all(p.exists() for p in records):
        assert parent.poll() is None and time.monotonic() < deadline, "workers never started"
        time.sleep(0.1)
    workers = _children(parent.pid)
    assert len(workers) == 2 and all(_alive(w) for w in workers)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 5
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers), "orphaned workers kept running"
    sizes = [p.stat().st_size for p in records]
    time.sleep(0.5)
    assert [p.stat().st_size for p in records] == sizes  # nobody writes any more
    run = SACConfig(learning_starts=10, net_arch=(8,), batch_size=8)
    status = check_runs("sac", [0, 1], RunSettings(steps=400, eval_every=200, eval_episodes=1,
                                                 max_episode_steps=20), out, run)
    assert set(status.values()) <= {"partial", "new"}
    again = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    for path in records:
        assert [r["step"] for r in read_jsonl(path)] == [0, 200, 400]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_watchdog_ends_a_worker_without_prctl(tmp_path):
    """Where prctl is unavailable, the watchdog thread ends a worker whose parent died."""
    code = (
        "import ctypes, os, sys, time\n"
        "import baselines.sb3_runs as runs\n"
        "pid = os.fork()\n"
        "if pid == 0:\n"
        "    def no_prctl(*a, **k):\n"
        "        raise OSError('no prctl here')\n"
        "    runs.ctypes.CDLL = no_prctl\n"
        "    runs.tie_to_parent(os.getppid(), poll_s=0.1)\n"
        "    time.sleep(30)\n"
        "    os._exit(0)\n"
        "print(pid, flush=True)\n"
        "time.sleep(0.5)\n"
        "os._exit(0)\n")  # the parent ends; its child should follow
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    child = int(out.stdout.split()[0])
    deadline = time.monotonic() + 5
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)


@pytest.mark.parametrize("argv", [
    ["iql", "train", "--dataset", "D", "--seeds", "0", "--steps", "1000000000",
     "--eval-every", "1", "--out", "OUT"],
    ["baselines", "train", "sac", "--seeds", "0", "--steps", "1000000000", "--eval-every", "1",
     "--out", "OUT"],
])
def test_a_run_whose_records_would_not_fit_is_refused_before_anything_is_written(tmp_path,
                                                                                  argv):
    """10^9 steps evaluated at every step: refused in one line naming the limit, with no run
    folder (it used to allocate until the kernel stopped it)."""
    import subprocess
    import sys

    argv = [str(tmp_path / "OUT") if a == "OUT" else str(tmp_path / "d.npz") if a == "D"
            else a for a in argv]
    run = subprocess.run([sys.executable, "-m", *argv], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2
    assert run.stderr.strip().startswith("error: ") and "at most 10,000" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and not (tmp_path / "OUT").exists()


def _edit_first_record(path: Path) -> None:
    lines = path.read_text().splitlines(keepends=True)
    lines[0] = lines[0].replace('"step": 0', '"step": 0, "edited": true')
    path.write_text("".join(lines))


@pytest.mark.parametrize("spoil", ["empty", "edit"])
def test_a_finished_iql_run_whose_records_changed_is_refused(tmp_path, spoil):
    from infra.run import RunError
    from iql import data as data_mod
    from iql import train
    from tests.iql.helpers import fake_backend, synthetic_arrays, tiny_config, train_tiny

    cfg = tiny_config()
    data = data_mod.prepare(synthetic_arrays(), "labels", 1000.0)
    out = tmp_path / "run"
    train_tiny(cfg, data, [0, 1], out, fake_backend(), progress=False)
    records = out / train.RECORDS_FILE
    if spoil == "empty":
        records.write_text("")
    else:
        _edit_first_record(records)
    with pytest.raises(RunError, match=r"results\.jsonl is not what the finished run wrote"):
        train_tiny(cfg, data, [0, 1], out, fake_backend(), progress=False)


@pytest.mark.parametrize("spoil", ["empty", "edit"])
def test_a_finished_sb3_run_whose_records_changed_is_refused(tmp_path, spoil):
    from baselines.run_state import RunPaths
    from baselines.sb3_runs import train_run
    from infra.run import RunError
    from tests.baselines.conftest import TINY_HP, TINY_RUN

    train_run("sac", 0, TINY_RUN, tmp_path, TINY_HP["sac"], progress=lambda line: None)
    records = RunPaths.of(tmp_path, "sac", 0).records
    if spoil == "empty":
        records.write_text("")
    else:
        _edit_first_record(records)
    with pytest.raises(RunError, match=r"seed0\.jsonl is not what the finished run wrote"):
        train_run("sac", 0, TINY_RUN, tmp_path, TINY_HP["sac"], progress=lambda line: None)
