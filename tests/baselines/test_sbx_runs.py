"""SAC and DDPG on sbx (the JAX port of SB3) run through the same lifecycle as SB3's: same
records, resume exactly from a plain-data checkpoint, and name their library."""

from __future__ import annotations

import dataclasses
import json

import pytest

from baselines import checkpoint
from baselines.config import DDPGConfig, SACConfig
from baselines.run_state import RunPaths, check_runs
from baselines.sb3_runs import algorithm, build_model, train_run
from infra.jsonl import read_jsonl
from infra.run import RunError
from tests.baselines.test_sb3_resume import Interrupted, interrupt_at, quiet

pytest.importorskip("sbx")


def sbx_hp(tiny_hp, method: str):
    return dataclasses.replace(tiny_hp[method], library="sbx")


@pytest.mark.parametrize("method", ["sac", "ddpg"])
def test_library_picks_the_implementation(tiny_hp, tiny_run, method):
    import sbx
    import stable_baselines3

    sb3_model = build_model(method, tiny_hp[method], tiny_run, 0)
    sbx_model = build_model(method, sbx_hp(tiny_hp, method), tiny_run, 0)
    assert type(sb3_model).__module__.startswith("stable_baselines3")
    assert type(sbx_model).__module__.startswith("sbx")
    assert algorithm(method, "sbx") is getattr(sbx, method.upper())
    assert algorithm(method, "sb3") is getattr(stable_baselines3, method.upper())
    assert checkpoint.is_jax(sbx_model) and not checkpoint.is_jax(sb3_model)


@pytest.mark.parametrize("method", ["sac", pytest.param("ddpg", marks=pytest.mark.slow)])
def test_an_sbx_run_resumes_exactly(tmp_path, tiny_hp, tiny_run, without_times, method):
    """Cut in the warm-up and again after learning started, with normalised observations
    and a final evaluation, an sbx run ends with the records of an uncut one."""
    hp = dataclasses.replace(sbx_hp(tiny_hp, method), normalize_observations=True,
                             observation_epsilon=1e-4)
    run = dataclasses.replace(tiny_run, final_episodes=3)
    whole = train_run(method, 0, run, tmp_path / "whole", hp, progress=quiet)
    out = tmp_path / "cut"
    for step in (20, 60):
        with pytest.raises(Interrupted):
            train_run(method, 0, run, out, hp, progress=quiet, on_checkpoint=interrupt_at(step))
        assert check_runs(method, [0], run, out, hp) == {0: "partial"}
    resumed = train_run(method, 0, run, out, hp, progress=quiet)
    cut, full = RunPaths.of(out, method, 0), RunPaths.of(tmp_path / "whole", method, 0)
    records = read_jsonl(cut.records)
    assert without_times(records) == without_times(read_jsonl(full.records))
    assert without_times(read_jsonl(cut.final)) == without_times(read_jsonl(full.final))
    assert resumed["sessions"] == 3 and whole["sessions"] == 1
    assert {r["library"] for r in records} == {"sbx"}
    assert json.loads(cut.settings.read_text())["hyperparameters"]["library"] == "sbx"
    kept = sorted(p.name.split(".", 1)[1] for p in cut.checkpoints.glob("step*"))
    assert kept == ["model.msgpack", "normalizer.json"]
    assert resumed["model"].endswith(".model.msgpack")
    assert resumed["machine"]["sbx-rl"]


def test_sb3_records_and_settings_stay_as_they_were(tmp_path, tiny_hp, tiny_run):
    """SB3, the default, is what a record or settings without `library` means (so runs
    made before sbx came in keep their records and settings)."""
    summary = train_run("sac", 0, tiny_run, tmp_path, tiny_hp["sac"], progress=quiet)
    paths = RunPaths.of(tmp_path, "sac", 0)
    assert all("library" not in r for r in read_jsonl(paths.records))
    assert "library" not in summary["settings"]["hyperparameters"]


@pytest.mark.slow
def test_a_run_of_one_library_refuses_the_other(tmp_path, tiny_hp, tiny_run):
    hp = sbx_hp(tiny_hp, "sac")
    with pytest.raises(Interrupted):
        train_run("sac", 0, tiny_run, tmp_path, hp, progress=quiet,
                  on_checkpoint=interrupt_at(40))
    with pytest.raises(RunError):
        train_run("sac", 0, tiny_run, tmp_path, tiny_hp["sac"], progress=quiet)


def test_a_damaged_sbx_checkpoint_is_refused_by_name(tmp_path, tiny_hp, tiny_run):
    hp = sbx_hp(tiny_hp, "ddpg")
    with pytest.raises(Interrupted):
        train_run("ddpg", 0, tiny_run, tmp_path, hp, progress=quiet,
                  on_checkpoint=interrupt_at(40))
    path = checkpoint.model_path(RunPaths.of(tmp_path, "ddpg", 0).checkpoints)
    assert path is not None and path.name.endswith(".model.msgpack")
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(RunError, match="model.msgpack"):
        train_run("ddpg", 0, tiny_run, tmp_path, hp, progress=quiet)


def test_options_sbx_lacks_are_refused():
    with pytest.raises(ValueError, match="target_update_interval"):
        SACConfig(library="sbx", target_update_interval=2)
    with pytest.raises(ValueError, match="library"):
        DDPGConfig(library="tensorflow")


def test_the_grid_runs_the_dex_groups_on_sbx_and_its_cross_check_on_both():
    """The group's `library` reaches the learner's command line and its config, and its
    label names it."""
    from baselines.cli import build_parser
    from baselines.config import default_hyperparameters
    from infra.cli import dataclass_from_args
    from pipeline.grid.experiments import load_grid
    from pipeline.grid.profiles import load_profile
    from pipeline.grid.stages import run_stage

    grid = load_grid()
    names = {"sb3": "SB3", "sbx": "sbx"}  # how a label names each library
    libraries = {}
    for profile, name in (("confirm", "sac_dex_authors"), ("confirm", "ddpg_dex_authors"),
                          ("libraries", "sac_dex_authors"),
                          ("libraries", "sac_dex_sb3_authors")):
        group = grid.group(name)
        argv = run_stage(grid, load_profile(profile), group).argv
        args = build_parser().parse_args(list(argv[2:]))
        config = dataclass_from_args(type(default_hyperparameters(args.method)), args)
        libraries[profile, name] = config.library
        assert f"({names[config.library]}," in group.label, group.label
    for group in grid.groups:  # every online group's label names its library
        if group.learner_kind.learns_online:
            library = dict(group.hyperparameters).get("library", "sb3")
            assert f"({names[library]}" in group.label, group.label
    assert libraries == {("confirm", "sac_dex_authors"): "sbx",
                         ("confirm", "ddpg_dex_authors"): "sbx",
                         ("libraries", "sac_dex_authors"): "sbx",
                         ("libraries", "sac_dex_sb3_authors"): "sb3"}

