"""Resolved stage specs, the stage runner's bookkeeping and freshness, and the import closure
that decides which files a stage depends on."""

import json
import os
import sys
import time
from pathlib import Path

import pytest

from pipeline.grid.experiments import load_grid
from pipeline.grid.profiles import load_profile
from pipeline.grid.sources import import_closure
from pipeline.grid.stage_spec import SpecError, StageSpec, read_spec, spec_from_json
from pipeline.grid.stages import stages
from pipeline.run import stage as stage_module
from pipeline.run.stage import execute, is_fresh


def _spec(**fields) -> StageSpec:
    base = {"key": "run-x", "kind": "run", "targets": ("stamps/x.done",), "inputs": ("in.txt",),
            "argv": ("-c", "import pathlib; p = pathlib.Path('out/made.txt'); "
                     "p.parent.mkdir(exist_ok=True); p.write_text('made')"),
            "entry": "x"}
    return StageSpec(**{**base, **fields})


def test_every_stage_of_every_profile_round_trips_through_its_json():
    grid = load_grid()
    for name in ("tiny", "smoke", "standard", "table2", "paper"):
        for s in stages(grid, load_profile(name)):
            assert spec_from_json(s.to_json(), "x") == s
            assert s.argv[:2] == ("-m", s.entry) and not any("$(" in a for a in s.argv)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(version=0), "not a version-1 stage spec"),
    (lambda d: d.update(colour="red"), "unknown field 'colour'"),
    (lambda d: d.pop("argv"), "missing field 'argv'"),
])
def test_a_bad_spec_file_is_one_error_naming_it(tmp_path, edit, message, capsys):
    data = json.loads(_spec().to_json())
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(SpecError, match=message):
        read_spec(path)
    assert stage_module.main([str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and message in err[0]
    path.write_text("{not json")
    with pytest.raises(SpecError, match="not valid JSON"):
        read_spec(path)


def test_the_runner_clears_runs_copies_and_stamps(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "old.txt").write_text("left by an earlier run")
    runs = tmp_path / "runs"
    for name in ("d0", "d1", "seed0.jsonl"):
        (runs / name).mkdir(parents=True) if name.startswith("d") else (runs / name).touch()
    spec = _spec(clear=("out",), strays="runs", copies=(("out/made.txt", "kept/made.txt"),),
                 marker="stamps/x.started", stamp="stamps/x.done")
    assert execute(spec, root=tmp_path) == 0
    assert not (tmp_path / "out" / "old.txt").exists()
    assert (tmp_path / "kept" / "made.txt").read_text() == "made"
    assert sorted(p.name for p in runs.iterdir()) == ["d0", "d1"]  # strays gone, replicates kept
    assert (tmp_path / "stamps/x.done").is_file() and not (tmp_path / "stamps/x.started").exists()


def test_a_failed_command_keeps_its_marker_and_the_next_start_resumes(tmp_path):
    failing = _spec(argv=("-c", "import pathlib, sys; p = pathlib.Path('out/part.txt'); "
                                "p.parent.mkdir(); p.write_text('half'); sys.exit(3)"),
                    clear=("out",), marker="stamps/x.started", stamp="stamps/x.done")
    (tmp_path / "out").mkdir()
    assert execute(failing, root=tmp_path) == 3
    assert (tmp_path / "stamps/x.started").is_file() and not (tmp_path / "stamps/x.done").exists()
    # the next start finds the marker: it does not clear what the interrupted run left
    resumed = _spec(argv=("-c", "import pathlib; assert pathlib.Path('out/part.txt').exists()"),
                    clear=("out",), marker="stamps/x.started", stamp="stamps/x.done")
    assert execute(resumed, root=tmp_path) == 0
    assert (tmp_path / "stamps/x.done").is_file()


def test_freshness_follows_make(tmp_path):
    spec = _spec(sources=("pkg/mod.py",))
    spec_file = tmp_path / "spec.json"
    for name in ("in.txt", "pkg/mod.py"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("x")
    spec_file.write_text(spec.to_json())
    assert not is_fresh(spec, spec_file, tmp_path)  # no target yet
    target = tmp_path / "stamps/x.done"
    target.parent.mkdir()
    target.touch()
    later = time.time() + 10
    os.utime(target, (later, later))
    assert is_fresh(spec, spec_file, tmp_path)
    for newer in (tmp_path / "in.txt", tmp_path / "pkg/mod.py", spec_file):
        os.utime(newer, (later + 5, later + 5))
        assert not is_fresh(spec, spec_file, tmp_path)
        os.utime(newer, (later - 5, later - 5))
    assert is_fresh(spec, spec_file, tmp_path)
    (tmp_path / "in.txt").unlink()
    assert not is_fresh(spec, spec_file, tmp_path)
    once = _spec(once=True)
    assert is_fresh(once, spec_file, tmp_path)  # made once: only its targets' existence counts


def test_the_runner_main_skips_a_fresh_stage(tmp_path, monkeypatch):
    monkeypatch.setattr(stage_module, "ROOT", tmp_path)
    spec = _spec(inputs=(), stamp="stamps/x.done")
    path = tmp_path / "spec.json"
    path.write_text(spec.to_json())
    (tmp_path / "out").mkdir()
    assert stage_module.main([str(path)]) == 0
    (tmp_path / "out/made.txt").unlink()
    later = time.time() + 10
    os.utime(tmp_path / "stamps/x.done", (later, later))
    assert stage_module.main(["--if-stale", str(path)]) == 0
    assert not (tmp_path / "out/made.txt").exists()  # fresh: not rerun


def test_a_stage_depends_on_the_code_its_command_imports_only():
    grid, profile = load_grid(), load_profile("standard")
    by_key = {s.key: s for s in stages(grid, profile)}
    iql = by_key["run-otr10"].sources
    assert "iql/learner.py" in iql and "env/evaluation.py" in iql and "contract/dataset.py" in iql
    assert "env/collect.py" not in iql and "otr/sinkhorn.py" not in iql
    label = by_key["label-square-mixed-v1-otr10"].sources
    assert "otr/sinkhorn.py" in label and not any(p.startswith(("env/", "iql/")) for p in label)
    assert "baselines/sb3_runs.py" in by_key["run-sac"].sources


def test_the_import_closure_follows_imports_at_any_depth(tmp_path):
    for path, text in {
        "pkg/__init__.py": "",
        "pkg/__main__.py": "from pkg.cli import main\n",
        "pkg/cli.py": "import os\n\ndef main():\n    from pkg import lazy\n",
        "pkg/lazy.py": "import other.util\n",
        "pkg/unused.py": "",
        "other/__init__.py": "",
        "other/util.py": "",
    }.items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text(text)
    from pipeline.grid import sources

    sources.project_packages.cache_clear()
    try:
        assert import_closure("pkg", tmp_path) == [
            "other/__init__.py", "other/util.py", "pkg/__init__.py", "pkg/__main__.py",
            "pkg/cli.py", "pkg/lazy.py"]
        assert import_closure("installed_elsewhere", tmp_path) == []
    finally:
        sources.project_packages.cache_clear()


def test_no_pipeline_module_parses_shell():
    pipeline = Path(stage_module.__file__).parents[1]
    assert len(list(pipeline.glob("*/*.py"))) > 30
    for path in pipeline.glob("**/*.py"):
        assert "shlex" not in path.read_text(), path.name
    assert sys.executable  # the runner starts commands with this interpreter


def test_a_module_constant_is_read_from_its_source_without_importing_it(tmp_path):
    from env.task import TASK_OPTIONS
    from pipeline.grid.sources import module_constant

    assert module_constant("env.task", "TASK_OPTIONS") == TASK_OPTIONS
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "mod.py").write_text("A = {'x': (1, 2)}\nB = make()\n")
    from pipeline.grid import sources

    sources.project_packages.cache_clear()
    try:
        assert module_constant("pkg.mod", "A", tmp_path) == {"x": (1, 2)}
        with pytest.raises(ValueError):
            module_constant("pkg.mod", "B", tmp_path)
        with pytest.raises(ValueError, match="no literal constant C"):
            module_constant("pkg.mod", "C", tmp_path)
    finally:
        sources.project_packages.cache_clear()


def test_a_second_start_of_a_running_stage_is_refused_and_touches_nothing(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "partial.txt").write_text("the running start's output")
    spec = _spec(clear=("out",), stamp="stamps/x.done")
    held = stage_module.take_lock(spec, tmp_path)  # as the running start holds it
    try:
        with pytest.raises(stage_module.StageBusy, match="run-x is already running"):
            execute(spec, root=tmp_path)
        assert (tmp_path / "out" / "partial.txt").exists()
        assert not (tmp_path / "stamps/x.done").exists()
        other = _spec(key="run-y", clear=("elsewhere",))  # another stage is not held up
        assert execute(other, root=tmp_path) == 0
    finally:
        os.close(held)
    assert execute(spec, root=tmp_path) == 0  # the lock went with its holder
    assert (tmp_path / "stamps/x.done").is_file()


def test_the_grid_loads_no_other_part_of_the_pipeline():
    """pipeline.grid is what the rest reads: none of its modules loads run, analysis or
    publish code (so the system Python that writes the make rules needs only the grid)."""
    from infra.paths import ROOT

    modules = [f"pipeline.grid.{p.stem}" for p in (ROOT / "pipeline" / "grid").glob("*.py")
               if p.stem != "__init__"]
    assert len(modules) >= 8
    loaded = {m: [f for f in import_closure(m) if f.startswith("pipeline/")
                  and not f.startswith(("pipeline/grid/", "pipeline/__init__"))]
              for m in modules}
    assert loaded == {m: [] for m in modules}
