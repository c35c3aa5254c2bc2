"""The Ray launcher's plan (no Ray needed): tasks derived from the grid's stages, seed chunks,
dependencies, resources and the chunk stages' make rules."""

import pytest

from infra.paths import ROOT
from pipeline.grid.experiments import GridError, budget, load_grid
from pipeline.grid.profiles import load_profile
from pipeline.grid.stage_spec import read_spec
from pipeline.grid.stages import chunk_name, run_stage, run_stages, seed_chunks, stages
from pipeline.run import launch
from pipeline.run.makefile import spec_file


def test_seed_chunks_and_their_folder_names():
    assert seed_chunks(list(range(10)), 4) == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    assert seed_chunks([0, 1], 5) == [[0, 1]]
    assert [chunk_name(c) for c in ([0, 1, 2, 3, 4], [7], [1, 3, 8])] == [
        "seeds-0-4", "seeds-7", "seeds-1_3_8"]
    with pytest.raises(GridError):
        seed_chunks([0, 1], 0)


def test_chunk_stages_train_their_seeds_into_subfolders():
    grid, profile = load_grid(), load_profile("standard")
    iql = run_stage(grid, profile, grid.group("otr10"), chunk=[5, 6, 7, 8, 9])
    assert "--seeds 5-9 " in iql.command
    assert iql.command.endswith("--out results/standard/runs/otr10/seeds-5-9")
    assert iql.targets == ("build/stamps/standard/otr10/seeds-5-9.done",)
    assert iql.key == "run-otr10-seeds-5-9"
    sac = run_stage(grid, profile, grid.group("sac"), chunk=[0, 2])
    assert "--seeds 0,2 " in sac.command and "--workers 2 " in sac.command
    assert sac.command.endswith("--out results/standard/runs/sac/seeds-0_2")
    with pytest.raises(GridError, match="not part of its seeds"):
        run_stage(grid, profile, grid.group("sac"), chunk=[3])  # standard trains SAC on 0-2
    # the whole group's stage is make's rule, unchanged by chunking
    whole = run_stage(grid, profile, grid.group("otr10"))
    assert whole.command.endswith("--out results/standard/runs/otr10")
    assert whole.targets == ("build/stamps/standard/otr10.done",)


def test_plan_covers_every_stage_and_seed_once_in_dependency_order():
    grid, profile = load_grid(), load_profile("paper")
    tasks = launch.plan(grid, profile, seeds_per_task=3, gpu_per_task=0.25, max_cpus=16)
    keys = [t.key for t in tasks]
    assert len(keys) == len(set(keys))
    for i, t in enumerate(tasks):
        assert all(keys.index(k) < i for k in t.needs)
    non_runs = [s.key for s in stages(grid, profile) if not s.key.startswith("run-")]
    assert [k for k in keys if not k.startswith("run-")] == non_runs
    assert {t.group for t in tasks if t.group} == {g.name for g in grid.for_profile(profile).groups}
    for g in grid.for_profile(profile).groups:
        mine = [t for t in tasks if t.group == g.name]
        b = budget(profile, g.budget)
        seeds = b.seed_list
        if g.kind == "reference":
            assert len(mine) == 1 and not mine[0].chunked and mine[0].cpus == 1
            continue
        replicates = len(run_stages(grid, profile, g))
        chunks = seed_chunks(seeds, 3)
        assert len(mine) == replicates * len(chunks)
        assert all(t.chunked == (len(chunks) > 1) for t in mine)
        covered = sorted(int(s) for t in mine for s in _seeds_of(t.stage.command))
        # each replicate's own seeds (distinct_seeds) or the budget's for every replicate
        replicate_ids = range(replicates) if replicates > 1 else [None]
        assert covered == sorted(s for r in replicate_ids for s in b.replicate_seeds(r))
        if replicates > 1 and len(chunks) > 1:
            assert {t.unit for t in mine} == {f"{g.name}-d{r}" for r in range(replicates)}
        for t in mine:
            if g.kind == "offline":
                assert (t.cpus, t.gpus) == (1, 0.25)
                # the labels (or the dataset) it trains on come first
                assert t.needs and t.needs[0].startswith(("label-", "data-"))
            else:
                assert t.gpus == 0 and t.cpus == len(_seeds_of(t.stage.command))


def _seeds_of(command: str) -> list[str]:
    text = command.split("--seeds ", 1)[1].split()[0]
    if "-" in text:
        a, b = text.split("-")
        return [str(s) for s in range(int(a), int(b) + 1)]
    return text.split(",")


def test_whole_groups_are_make_stages_and_cpus_fit_the_largest_machine():
    grid, profile = load_grid(), load_profile("paper")
    tasks = launch.plan(grid, profile, seeds_per_task=0, max_cpus=4)
    made = {s.key: s for s in stages(grid, profile)}
    assert [t.key for t in tasks] == list(made)
    assert all(t.stage == made[t.key] and not t.chunked for t in tasks)
    assert {t.cpus for t in tasks if t.group == "sac"} == {4}
    assert all(t.gpus == 0 for t in tasks)  # no GPU share asked for


def test_chunk_stages_are_specs_the_stage_runner_reads(tmp_path, monkeypatch):
    grid, profile = load_grid(), load_profile("smoke")
    stage = run_stage(grid, profile, grid.group("otr10"), chunk=[1])
    task = launch.Task(stage, (), 1, 0, group="otr10", unit="otr10", whole=None)
    monkeypatch.setattr(launch, "ROOT", tmp_path)
    monkeypatch.setattr(launch, "write_makefile", lambda *a: None)
    launch.write_launch_files("smoke", [task])
    path = tmp_path / spec_file("smoke", stage.key)
    assert read_spec(path) == stage
    argv = launch.stage_argv("smoke", stage.key)
    assert argv[1:] == ["-m", "pipeline.run.stage", "--if-stale", spec_file("smoke", stage.key)]
    assert "--seeds 1 " in stage.command and stage.run_dir.endswith("runs/otr10/seeds-1")


def test_task_environment_leaves_the_parent_make_out(monkeypatch):
    monkeypatch.setenv("MAKEFLAGS", "-j2 --jobserver-auth=3,4")
    monkeypatch.delenv("JAX_PLATFORMS", raising=False)
    env = launch.task_env(gpu=False)
    assert "MAKEFLAGS" not in env and env["JAX_PLATFORMS"] == "cpu"
    assert env["XLA_PYTHON_CLIENT_PREALLOCATE"] == "false"
    assert "JAX_PLATFORMS" not in launch.task_env(gpu=True)


def test_bad_arguments_are_one_line_usage_errors(capsys):
    assert launch.main(["--profile", "smoke", "--seeds-per-task", "-1", "--dry-run"]) == 2
    assert launch.main(["--profile", "nope", "--dry-run"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error: ") for line in err)


def _stored_smoke() -> dict:
    import json

    return json.loads((ROOT / "results/stored/smoke/summary.json").read_text())


def test_the_launch_comparison_fails_on_any_difference_but_offline_rounding():
    import copy

    from pipeline.analysis.check import compare_same_runs, load_tolerances

    tol = load_tolerances()
    make = _stored_smoke()
    assert compare_same_runs(copy.deepcopy(make), make, tol, 0.0) == []
    offline = next(n for n, g in make["groups"].items() if g["kind"] == "offline")
    online = next(n for n, g in make["groups"].items() if g["kind"] == "online")
    ours = copy.deepcopy(make)
    ours["groups"][online]["final"]["mean"] += 1e-12  # SB3 seeds run alone either way
    assert compare_same_runs(ours, make, tol, 0.05)
    ours = copy.deepcopy(make)
    ours["datasets"] = {}
    assert compare_same_runs(ours, make, tol, 0.05)
    ours = copy.deepcopy(make)
    ours["groups"][offline]["curve_per_seed"][0][-1] += 0.04
    assert compare_same_runs(ours, make, tol, 0.05) == []
    assert compare_same_runs(ours, make, tol, 0.0)
    ours["groups"][offline]["curve_per_seed"][0][-1] += 0.02
    assert compare_same_runs(ours, make, tol, 0.05)
    ours = copy.deepcopy(make)
    ours["groups"][offline]["seeds"] = [0]
    assert compare_same_runs(ours, make, tol, 0.05)
    ours = copy.deepcopy(make)
    del ours["groups"][offline]
    assert compare_same_runs(ours, make, tol, 0.05)


def test_groups_limit_the_plan_to_their_stages_and_inputs():
    grid, profile = load_grid(), load_profile("tiny")
    tasks = launch.plan(grid, profile, 1, groups=["otr10", "sac", "zero"])
    keys = [t.key for t in tasks]
    assert keys == ["data-square-mixed-v1", "label-square-mixed-v1-otr10", "run-otr10-seeds-0",
                    "run-otr10-seeds-1", "run-sac-seeds-0", "run-sac-seeds-1", "run-zero"]
    with pytest.raises(GridError, match="no group bc_authors"):
        launch.plan(grid, profile, 1, groups=["otr10", "bc_authors"])


def test_the_launch_comparison_of_some_groups(tmp_path, capsys):
    import json

    from pipeline.analysis import check

    make = _stored_smoke()
    ours = {**make, "groups": {k: make["groups"][k] for k in ("otr10", "sac", "zero")},
            "missing": sorted(set(make["groups"]) - {"otr10", "sac", "zero"})}
    a, b = tmp_path / "ours.json", tmp_path / "make.json"
    a.write_text(json.dumps(ours))
    b.write_text(json.dumps(make))
    argv = ["--profile", "smoke", "--summary", str(a), "--against", str(b)]
    assert check.main(argv) == 1  # the groups it did not run are missing
    assert check.main([*argv, "--groups", "otr10,sac,zero"]) == 0
    assert check.main([*argv, "--groups", "otr10,bc"]) == 1
    assert "no group bc" in capsys.readouterr().err
    assert check.main(["--profile", "smoke", "--groups", "otr10"]) == 2  # needs --against
