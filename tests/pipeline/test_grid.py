"""The experiment grid: validation, generated make rules, and a test-only learner and dataset
declared in a temporary experiments file flowing through summary, check and tables."""

import copy
import dataclasses
import tomllib

import numpy as np
import pytest

from env.evaluation import eval_record
from infra.jsonl import append_jsonl, read_json
from infra.paths import ROOT
from pipeline.analysis.check import TOLERANCES, compare
from pipeline.analysis.summary import build_summary
from pipeline.analysis.tables import comparison_rows
from pipeline.grid.experiments import EXPERIMENTS_FILE, GridError, budget, load_grid, parse_grid
from pipeline.grid.profiles import load_profile
from pipeline.grid.stages import stages
from pipeline.run.makefile import makefile, write_makefile
from pipeline.run.schedule import run_costs

EXTRA = """
[datasets.square-tiny-v0]
task = "square"
mixture = "mixed-v1"
seed_offset = 7
description = "a test-only dataset"

[learners.cqltest]
kind = "offline"
module = "cqltest"
rewards = ["labels"]
description = "a test-only offline learner"

[[groups]]
name = "cql_tiny"
label = "CQL-test on tiny"
learner = "cqltest"
dataset = "square-tiny-v0"
labeller = "otr10"
budget = "headline"
"""


def grid_data() -> dict:
    with EXPERIMENTS_FILE.open("rb") as handle:
        return tomllib.load(handle)


def extended_grid(tmp_path):
    path = tmp_path / "experiments.toml"
    path.write_text(EXPERIMENTS_FILE.read_text() + EXTRA)
    return path, load_grid(path)


def rules_and_commands(grid, profile) -> str:
    """The make rules of a profile and, below them, every stage's command (in its spec)."""
    return "\n".join([makefile(grid, profile), *(s.command for s in stages(grid, profile))])


def test_repository_grid_is_valid_and_names_every_group_once():
    grid = load_grid()
    names = [g.name for g in grid.groups]
    assert names[:2] == ["otr10", "otr1"] and len(set(names)) == len(names)
    for name in ("smoke", "standard", "paper"):
        assert stages(grid, load_profile(name))


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["groups"][0].update(learner="nope"), "unknown learner"),
    (lambda d: d["groups"][0].update(dataset="nope"), "unknown dataset"),
    (lambda d: d["groups"][0].update(labeller="none"), "cannot use a 'none' labeller"),
    (lambda d: d["groups"][1].update(name="otr10"), "group names repeat"),
    (lambda d: d["labellers"]["otr1"].update(demos=0), "demos >= 1"),
    (lambda d: d["tasks"]["square"].update(trajectory="circle"), "trajectory"),
    (lambda d: d["groups"][0].update(name="a b"), "may hold only"),
    (lambda d: d["tasks"]["square"].update(colour="red"), "unknown option 'colour'"),
    (lambda d: d["tasks"]["authors"].update(reward="mine"), "reward must be one of"),
    (lambda d: d["labellers"]["constant"].pop("value"), "numeric value"),
    (lambda d: d.update(diagnostics=[{"dataset": "square-mixed-v1", "labeller": "true"}]),
     "writes no labels"),
    (lambda d: d["labellers"]["otr10-std"].update(options=["--x", "a b"]), "options must"),
    (lambda d: d["variants"][0]["groups"].update(nope={}), "variant authors: unknown group"),
    (lambda d: d["variants"][0]["datasets"].clear(), "which datasets does not replace"),
    (lambda d: d["variants"][0]["groups"]["otr1"].update(learner="bc"),
     r"groups.otr1: unknown key 'learner'"),
    (lambda d: d["variants"][0].update(task="nope"), "unknown task 'nope'"),
    (lambda d: d["variants"].append(d["variants"][0]), r"group names repeat: \['bc_authors'"),
    (lambda d: d["variants"][0].update(budgets=["authors"]), "budgets: must map"),
    (lambda d: d["variants"][0].update(groups={}), "groups must name"),
])
def test_bad_grid_entries_are_named(edit, message):
    data = copy.deepcopy(grid_data())
    edit(data)
    with pytest.raises(GridError, match=message):
        parse_grid(data)


def test_makefile_has_one_rule_per_stage_and_only_untracked_stamps():
    grid = load_grid()
    profile = load_profile("smoke")
    text = rules_and_commands(grid, profile)
    for g in grid.for_profile(profile).groups:
        n = budget(profile, g.budget).datasets if g.kind == "offline" else 1
        keys = [g.name] if n == 1 else [f"{g.name}-d{r}" for r in range(n)]
        for key in keys:
            assert f"build/stamps/smoke/{key}.done :" in text
        assert f"results/smoke/runs/{g.name}" in text
    done = [w for w in text.split() if w.endswith(".done")]
    assert done and all(w.startswith("build/stamps/smoke/") for w in done)


def test_replicated_groups_train_on_disjoint_dataset_replicates():
    grid = load_grid()
    profile = {**load_profile("smoke"), "budgets": {
        **load_profile("smoke")["budgets"],
        "regime": {"seeds": "0", "steps": 10, "eval_every": 5, "datasets": 3}}}
    text = rules_and_commands(grid, profile)
    for r, suffix in enumerate(("", "-r1", "-r2")):
        assert (f"env collect --out data/smoke/square-low-v1{suffix} --seed {300 + r} "
                in text)
        assert (f"--dataset data/smoke/square-low-v1{suffix}/labels-otr10.npz --learner iql "
                f"--rewards labels "
                f"--seeds 0 --steps 10 --eval-every 5 --eval-episodes 10 --no-progress --out "
                f"results/smoke/runs/otr10_low/d{r}") in text
    assert "baselines replay sac --seed 402 " in text
    clash = {**profile, "data_seed": 0}
    medium = dataclasses.replace(grid.datasets["square-medium-v1"], seed_offset=298)
    grid.datasets["square-medium-v1"] = medium  # replicates 298, 299, 300
    with pytest.raises(GridError, match="share collection seed 300"):
        makefile(grid, clash)


def test_spec_files_change_only_with_their_own_stage(tmp_path, monkeypatch):
    import pipeline.run.makefile as grid_module

    monkeypatch.setattr(grid_module, "ROOT", tmp_path)
    profiles = tmp_path / "profiles.toml"
    original = (grid_module.PROFILES_FILE).read_text()
    profiles.write_text(original)
    write_makefile("smoke", tmp_path / "smoke.mk", profiles_path=profiles)
    cmd = tmp_path / "smoke/run-otr10.json"  # beside the rules
    before = cmd.stat().st_mtime_ns
    # Editing another profile leaves smoke's spec files untouched.
    edited = original.replace("expected_minutes = 47", "expected_minutes = 48")
    assert edited != original, "the extended profile's expected_minutes line moved"
    profiles.write_text(edited)
    write_makefile("smoke", tmp_path / "smoke.mk", profiles_path=profiles)
    assert cmd.stat().st_mtime_ns == before
    # Editing smoke's headline budget rewrites the headline run's spec file.
    profiles.write_text(original.replace(
        'budgets.headline = { seeds = "0-1", steps = 2000',
        'budgets.headline = { seeds = "0-1", steps = 3000'))
    write_makefile("smoke", tmp_path / "smoke.mk", profiles_path=profiles)
    assert '"--steps",\n  "3000"' in cmd.read_text()


def test_unknown_profile_is_one_error(tmp_path):
    with pytest.raises(GridError, match="unknown profile 'nope'"):
        write_makefile("nope", tmp_path / "x.mk")


def _write_runs(directory, finals, method, steps=(0, 1000, 2000)):
    for seed, final in enumerate(finals):
        records = [eval_record(method, seed, step, np.full(10, final * 500 * (k + 1) / len(steps)),
                               [500] * 10) for k, step in enumerate(steps)]
        append_jsonl(directory / f"seed{seed}.jsonl", records)


def test_a_new_learner_and_dataset_flow_through_rules_summary_check_and_tables(tmp_path):
    path, grid = extended_grid(tmp_path)
    group = grid.group("cql_tiny")
    assert (group.learner, group.dataset, group.kind) == ("cqltest", "square-tiny-v0", "offline")
    text = rules_and_commands(grid, load_profile("smoke"))
    assert ("python -m cqltest train --dataset data/smoke/square-tiny-v0/labels-otr10.npz "
            "--learner cqltest --rewards labels") in text
    assert ("data/smoke/square-tiny-v0/experts.npz data/smoke/square-tiny-v0/unlabeled.npz "
            "results/smoke/datasets/square-tiny-v0/experts.json "
            "results/smoke/datasets/square-tiny-v0/unlabeled.json &:") in text
    results = tmp_path / "results"
    _write_runs(results / "runs" / "otr10", [0.8, 0.82], "iql")
    _write_runs(results / "runs" / "cql_tiny", [0.6, 0.61], "cqltest")  # smoke's headline budget
    summary, timing = build_summary("smoke", grid=grid, results=results)
    assert set(summary["groups"]) == {"otr10", "cql_tiny"}
    assert summary["groups"]["cql_tiny"]["label"] == "CQL-test on tiny"
    assert "cql_tiny" in timing["wall_s_per_seed"]
    assert timing["steps"]["cql_tiny"] == summary["groups"]["cql_tiny"]["final_step"]
    with TOLERANCES.open("rb") as handle:
        tolerances = tomllib.load(handle)
    assert compare(summary, copy.deepcopy(summary), tolerances) == []
    moved = copy.deepcopy(summary)
    moved["groups"]["cql_tiny"]["final"]["mean"] += 0.3
    assert any("cql_tiny final mean" in f for f in compare(summary, moved, tolerances))
    rows = comparison_rows(summary, grid)
    assert [r[0] for r in rows] == ["OTR + IQL (10 demos)", "CQL-test on tiny"]
    assert rows[1][2] == "2,000" and rows[1][3] == "–"  # gradient steps, no env steps


def test_recheck_by_role_takes_the_roles_datasets_and_labellers():
    from pipeline.run.recheck import of_roles

    grid = load_grid()
    headline, one_demo = grid.role("headline"), grid.role("one_demo")
    datasets, labellers = of_roles(grid, ["headline", "one_demo"])
    assert datasets == sorted({headline.dataset, one_demo.dataset})
    assert labellers == sorted({headline.labeller, one_demo.labeller})
    assert of_roles(grid, ["headline"]) == ([headline.dataset], [headline.labeller])


def test_recheck_stages_write_only_into_the_scratch_folder():
    from pipeline.run.recheck import scratch_stages

    moved = scratch_stages("standard", "build/recheck/standard")
    text = " ".join(" ".join([s.command, *s.targets, *s.clear, *(b for _, b in s.copies)])
                    for s in moved)
    assert "data/standard/" not in text.replace("build/recheck/standard/data/", "")
    assert "results/standard/" not in text.replace("build/recheck/standard/results/", "")
    assert "otr label" in text and "env collect" in text and "iql" not in text


def _make_list(text, name):
    line = next(x for x in text.splitlines() if x.startswith(f"{name} := "))
    return line.split(" := ", 1)[1].split()


def test_runs_are_listed_longest_first_after_their_inputs():
    grid = load_grid()
    profile = load_profile("standard")
    order = _make_list(makefile(grid, profile), "GRID_RUN_STAMPS")
    # Without measured times: seed-steps, the 10-seed headline groups first, references last.
    assert order[:2] == ["build/stamps/standard/otr10.done", "build/stamps/standard/otr1.done"]
    assert order[-1] == "build/stamps/standard/expert_authors.done"
    # Measured times (timing.json) win once every run stage has one: offline seeds share one
    # process (its wall time), online seeds run one after another (their sum).
    costs = run_costs(grid, profile)
    walls = {g.name: {str(s): 1.0 for s in budget(profile, g.budget).seed_list}
             for g in grid.for_profile(profile).groups
             if budget(profile, g.budget).datasets == 1 or g.kind != "offline"}
    for g in grid.for_profile(profile).groups:
        b = budget(profile, g.budget)
        if g.kind == "offline" and b.datasets > 1:
            walls[g.name] = {f"d{r}/{s}": 1.0 for r in range(b.datasets)
                             for s in b.replicate_seeds(r)}
    walls["bc"] = {s: 5000.0 for s in walls["bc"]}
    walls["sac"] = {s: 1500.0 for s in walls["sac"]}  # 3 seeds: 4500 s in all
    steps = {g.name: budget(profile, g.budget).steps for g in grid.for_profile(profile).groups}
    timing = {"wall_s_per_seed": walls, "steps": steps}
    timed = run_costs(grid, profile, timing)
    assert timed["run-bc"] == 5000.0 and timed["run-sac"] == 4500.0
    assert timed.keys() == costs.keys()
    order = _make_list(makefile(grid, profile, timing), "GRID_RUN_STAMPS")
    assert order[:2] == ["build/stamps/standard/bc.done", "build/stamps/standard/sac.done"]
    # Times measured at another budget's steps, or without their steps, are not used.
    assert run_costs(grid, profile, {**timing, "steps": {**steps, "bc": 20000}}) == costs
    assert run_costs(grid, profile, {"wall_s_per_seed": walls}) == costs
    # A stage without a measured time (here: one seed missing) falls back to seed-steps.
    del walls["bc"]["0"]
    assert run_costs(grid, profile, timing) == costs
    # The inputs are the files the runs read, every one made by a data or label stage.
    text = makefile(grid, profile)
    inputs = _make_list(text, "GRID_RUN_INPUTS")
    assert "data/standard/square-mixed-v1/labels-otr10.npz" in inputs
    assert "data/standard/square-low-v1-r2/unlabeled.npz" in inputs
    made = {t for line in text.splitlines() if " | setup" in line
            for t in line.replace(" &:", " :").split(" : ", 1)[0].split()}
    assert all(f.startswith("data/standard/") and f in made for f in inputs)
    assert not any(f.endswith(".done") or "wildcard" in f for f in inputs)
    # The replay datasets (an online learner trains for each) come first, then the rest.
    replays = ["data/standard/square-replay-v1/unlabeled.npz",
               "data/standard/square-replay-v1-r1/unlabeled.npz",
               "data/standard/square-replay-v1-r2/unlabeled.npz"]
    assert set(inputs[:3]) == set(replays) and not any("replay" in f for f in inputs[3:]
                                                    if "labels" not in f)


def test_constant_and_ablation_labellers_have_stages():
    text = rules_and_commands(load_grid(), load_profile("smoke"))
    assert ("python -m env relabel --data data/smoke/square-mixed-v1/unlabeled.npz --constant 1.0"
            " --out data/smoke/square-mixed-v1/labels-constant.npz") in text
    assert ("--out data/smoke/square-mixed-v1/labels-otr10-std.npz --standardize --epsilon 0.05"
            " --iterations 500") in text
    assert ("--dataset data/smoke/square-mixed-v1/labels-constant.npz --learner iql "
            "--rewards labels") in text


def test_control_rows_use_paired_or_welch_intervals():
    from pipeline.analysis.tables import control_rows

    def g(label, finals, seeds):
        return {"label": label, "final_per_seed": finals, "seeds": seeds,
                "final": {"mean": float(np.mean(finals))}}

    summary = {"groups": {"otr10": g("OTR", [0.9, 0.92, 0.91], [0, 1, 2]),
                          "constant": g("const", [0.8, 0.83, 0.8], [0, 1, 2]),
                          "bc": g("BC", [0.85, 0.86], [0, 1]),
                          "zero": g("zero", [0.4, 0.4], [0, 1]),
                          "expert": g("expert", [0.95, 0.95], [0, 1])}}
    rows = control_rows(summary, "otr10", ["constant", "bc", "missing"])
    assert [r[3] for r in rows] == ["paired t", "Welch t"]
    assert rows[0][2].startswith("+0.100 [")


def test_regimes_have_disjoint_seeds_and_their_own_controls():
    from pipeline.analysis.tables import regime_control_rows

    grid = load_grid()
    text = rules_and_commands(grid, load_profile("standard"))
    assert "--seed 0 --experts 10 --unlabeled 100 --trajectory square --mixture mixed-v1" in text
    assert "--seed 100 --experts 10 --unlabeled 100 --trajectory square --mixture medium-v1" \
        in text
    data = copy.deepcopy(grid_data())
    data["datasets"]["square-medium-v1"]["seed_offset"] = 0
    with pytest.raises(GridError, match="distinct seed_offset"):
        parse_grid(data)

    def g(label, mean):
        return {"label": label, "final_per_seed": [mean, mean + 0.01, mean - 0.01],
                "seeds": [0, 1, 2], "final": {"mean": mean}}

    summary = {"groups": {"otr10_medium": g("OTR m", 0.8), "constant_medium": g("c m", 0.7),
                          "bc_medium": g("bc m", 0.6), "otr10": g("OTR", 0.9)}}
    rows = regime_control_rows(summary, grid)
    medium = [r for r in rows if r[0] == "square-medium-v1"]
    assert [r[1] for r in medium] == ["OTR m − c m", "OTR m − bc m"]


def test_grid_task_options_are_the_environments():
    from env.task import TASK_OPTIONS
    from pipeline.grid.experiments import TASK_OPTIONS as GRID_OPTIONS

    assert GRID_OPTIONS == TASK_OPTIONS


def test_task_options_reach_every_stage_that_runs_the_environment():
    grid = load_grid()
    text = rules_and_commands(grid, load_profile("smoke"))
    options = ("--trajectory authors_square --reward surrol --termination surrol --expert surrol "
               "--observation surrol --roll surrol")
    lines = [line for line in text.splitlines()
             if "authors" in line and line.startswith("python -m")]
    collect = [line for line in lines if "env collect" in line and "authors-mixed-v1" in line]
    online = [line for line in lines if "baselines" in line]
    assert len(collect) == 1 and options in collect[0] and "--seed 200 " in collect[0]
    assert len(online) == 7 and all(options in line for line in online)  # 2 as DEX has them
    # a task row with only a trajectory gives the same command as before the options existed
    assert "--unlabeled 20 --trajectory square --mixture mixed-v1" in text


def test_online_groups_not_named_after_their_learner_get_their_own_folder():
    grid = load_grid()
    text = rules_and_commands(grid, load_profile("smoke"))
    sac, sac_authors = grid.group("sac"), grid.group("sac_authors")
    assert sac.run_dir == "runs/sac" and grid.group("expert").run_dir == "runs/expert"
    assert sac_authors.run_dir == "runs/sac_authors/sac"
    assert "--out results/smoke/runs/sac_authors" in text
    stage = {s.key: s for s in stages(grid, load_profile("smoke"))}["run-sac_authors"]
    assert stage.clear == ("results/smoke/runs/sac_authors/sac",)
    assert grid.group("otr10_authors").run_dir == "runs/otr10_authors"


def test_a_group_runs_only_in_the_profiles_it_names():
    data = grid_data()
    name = data["groups"][-1]["name"]
    data["groups"][-1]["profiles"] = ["smoke", "paper"]
    grid = parse_grid(data)
    standard = rules_and_commands(grid, load_profile("standard"))
    smoke = rules_and_commands(grid, load_profile("smoke"))
    assert f"runs/{name}" not in standard and f"runs/{name}" in smoke
    data = tomllib.loads(EXPERIMENTS_FILE.read_text())
    data["groups"][0]["profiles"] = "smoke"
    with pytest.raises(GridError, match="profiles must be a non-empty list"):
        parse_grid(data)


def test_a_profile_groups_list_limits_its_stages():
    grid = load_grid()
    extended = load_profile("extended")
    kept = [g.name for g in grid.for_profile(extended).groups]
    assert kept == [g.name for g in grid.groups if g.name in extended["groups"]]
    rules = rules_and_commands(grid, extended)
    assert "runs/otr10_low" in rules and "runs/otr10/" not in rules
    assert "square-medium-v1" not in rules  # no group of the profile uses it: not collected
    for listed, message in ((["nonesuch"], "cannot run: nonesuch"), ([], "non-empty list"),
                            ("otr10", "non-empty list")):
        with pytest.raises(GridError, match=message):
            grid.for_profile({**extended, "groups": listed})


def test_the_extended_profile_reaches_past_every_standard_budget():
    grid = load_grid()
    extended, standard = load_profile("extended"), load_profile("standard")
    assert extended["curves_against"] == "standard" and extended["curves_only"] is True
    for g in grid.for_profile(extended).groups:
        if g.kind in ("offline", "online"):
            long, short = budget(extended, g.budget), budget(standard, g.budget)
            assert long.steps >= 2 * short.steps
            assert short.steps % long.eval_every == 0  # the curve is read at the standard budget


def test_recheck_selects_datasets_and_labellers():
    from pipeline.run.recheck import scratch_stages
    from pipeline.run.stage_graph import stage_needs

    keys = [s.key for s in scratch_stages("standard", "build/recheck/x", ["square-mixed-v1"],
                                          ["otr10", "otr1"])]
    assert keys == ["data-square-mixed-v1", "subset-square-mixed-v1-1",
                    "label-square-mixed-v1-otr10", "label-square-mixed-v1-otr1"]
    every = scratch_stages("standard", "build/recheck/x")
    assert {s.key for s in every} > set(keys)
    assert stage_needs(every)["label-square-mixed-v1-otr10"] == ("data-square-mixed-v1",)


def test_the_grids_copies_of_env_names_agree():
    """pipeline may not import env: its copies of the mixture names and the episode block
    must equal env's."""
    from env.behaviour import MIXTURES
    from env.seeds import BLOCK
    from pipeline.grid.experiments import MIXTURE_NAMES
    from pipeline.grid.profiles import EPISODE_BLOCK

    assert MIXTURE_NAMES == tuple(MIXTURES) and EPISODE_BLOCK == BLOCK



def test_otr_label_options_of_the_grid_are_otrs():
    """The grid's copy of `otr label`'s options equals otr's parser (less the ones the label
    stage sets itself), and a labeller with an unknown option is refused when read."""
    from otr.cli import build_parser
    from pipeline.grid.experiments import OTR_LABEL_OPTIONS

    label = next(a for a in build_parser()._subparsers._group_actions[0].choices.values()
                 if any("--experts" in x.option_strings for x in a._actions))
    options = {o for a in label._actions for o in a.option_strings if o.startswith("--")}
    assert options - {"--help", "--experts", "--dataset", "--out"} == set(OTR_LABEL_OPTIONS)
    text = (ROOT / "experiments.toml").read_text().replace('"--epsilon", "0.05"',
                                                           '"--epsilom", "0.05"', 1)
    with pytest.raises(GridError, match="unknown otr label option '--epsilom'; did you mean "
                                        "'--epsilon'"):
        parse_grid(tomllib.loads(text))


def test_distinct_seeds_give_each_dataset_replicate_seeds_of_its_own():
    """The regime budgets set distinct_seeds: replicate r trains seed r (so its evaluation
    episodes are its own too); the extended profile's do not: every replicate trains seed 0."""
    tiny = {s.key: s for s in stages(load_grid(), load_profile("tiny")) if s.group}
    assert "--seeds 0 " in tiny["run-constant_mixed-d0"].command
    assert "--seeds 1 " in tiny["run-constant_mixed-d1"].command
    assert tiny["run-constant_mixed-d1"].seeds == (1,)
    standard = {s.key: s for s in stages(load_grid(), load_profile("standard")) if s.group}
    assert "--seeds 2 " in standard["run-constant_low-d2"].command
    extended = {s.key: s for s in stages(load_grid(), load_profile("extended")) if s.group}
    assert {s.seeds for k, s in extended.items() if k.startswith("run-constant_low-d")} == {(0,)}
    b = budget({**load_profile("tiny"), "budgets": {"r": {
        "seeds": "0-1", "steps": 10, "eval_every": 5, "datasets": 3,
        "distinct_seeds": True}}}, "r")
    assert [b.replicate_seeds(r) for r in range(3)] == [[0, 1], [2, 3], [4, 5]]


def test_grid_rows_are_typed_and_frozen():
    from pipeline.grid.rows import Dataset, Labeller, Learner, Method, Task

    grid = load_grid()
    kinds = ((grid.tasks, Task), (grid.datasets, Dataset), (grid.labellers, Labeller),
             (grid.learners, Learner), (grid.methods, Method))
    for rows, cls in kinds:
        assert rows and all(isinstance(r, cls) and r.name == n for n, r in rows.items())
    mixed = grid.datasets["square-mixed-v1"]
    assert mixed.collected and mixed.mixture == "mixed-v1"
    with pytest.raises(dataclasses.FrozenInstanceError):
        mixed.seed_offset = 1  # type: ignore[misc]
    task = grid.tasks[mixed.task]
    assert task.arguments()[:2] == ["--trajectory", dict(task.options)["trajectory"]]
    assert grid.labellers["otr10"].labeller_kind.uses_demos and grid.labellers["otr10"].demos == 10


def test_the_papers_numbers_are_declared_with_their_groups():
    grid = load_grid()
    assert grid.group("otr10_authors").paper_value == 0.81
    assert grid.group("otr10").paper and grid.group("otr10").paper_value is None
    lines = (ROOT / "pipeline" / "analysis" / "tables.py").read_text().splitlines()
    code = "\n".join(line for line in lines if not line.startswith("PAPER_TABLE2 = "))
    assert not any(f'"{g.name}"' in code for g in grid.groups)  # no group typed there
    for bad, message in (({"paper_value": 0.5}, "beside paper"),
                         ({"paper": "0.5", "paper_value": 5}, r"in \[0, 1\]"),
                         ({"paper": 0.5}, "as text")):
        data = copy.deepcopy(grid_data())
        data["groups"][0].pop("paper", None)
        data["groups"][0].update(bad)
        with pytest.raises(GridError, match=message):
            parse_grid(data)


def test_the_score_anchors_are_declared_reference_policies():
    from pipeline.analysis.aggregate import group_score

    grid = load_grid()
    assert grid.score_anchors() == ("zero", "expert")
    groups = {"z": {"learner": "zero", "task": "square", "final": {"mean": 100.0}},
              "e": {"learner": "expert", "task": "square", "final": {"mean": 300.0}}}
    assert group_score(groups, 200.0, task="square") == 50.0
    assert group_score(groups, 200.0, task="square", anchors=("expert", "zero")) == 50.0
    assert group_score(groups, 200.0, task="square", anchors=(None, "expert")) is None
    for bad, message in ((("iql", "floor"), "on a reference policy"),
                         (("random", "middle"), "must be one of"),
                         (("random", "floor"), "one learner only")):
        data = copy.deepcopy(grid_data())
        data["learners"][bad[0]]["score_anchor"] = bad[1]
        with pytest.raises(GridError, match=message):
            parse_grid(data)


def test_a_methods_profiles_limit_where_its_regime_groups_run():
    from pipeline.analysis.tables import regime_rows

    grid = load_grid()
    td3bc = [g for g in grid.groups if g.learner == "td3bc"]
    assert {g.method for g in td3bc} == {"td3bc_otr10", "td3bc_constant", "td3bc_true_reward"}
    assert all(g.profiles == ("tiny", "paper") for g in td3bc)
    for profile in ("standard", "smoke"):
        assert not [g for g in grid.for_profile(profile).groups if g.learner == "td3bc"]
    paper = grid.for_profile("paper")
    assert len([g for g in paper.groups if g.learner == "td3bc"]) == 3 * len(grid.regimes)
    assert [g.name for g in grid.for_profile("tiny").groups
            if g.learner == "td3bc"] == ["td3bc_otr10_low"]
    data = copy.deepcopy(grid_data())
    data["methods"]["td3bc_otr10"]["profiles"] = ["nowhere"]
    data["regimes"][0]["profiles"] = ["tiny"]  # no profile allows both: no group
    names = {g.name for g in parse_grid(data).groups}
    assert f"td3bc_otr10_{data['regimes'][0]['name']}" not in names
    data["methods"]["td3bc_otr10"]["profiles"] = "smoke"
    with pytest.raises(GridError, match="profiles must be a non-empty list"):
        parse_grid(data)
    stored = read_json(ROOT / "results/stored/standard/summary.json")
    header, rows = regime_rows(stored, grid)
    assert header[:2] == ["method", "learner"]
    assert {r[1] for r in rows} == {"iql", "bc"}


def test_the_launcher_test_takes_the_first_group_of_each_kind(capsys):
    from pipeline.run.makefile import main, one_per_kind

    tiny = load_grid().for_profile(load_profile("tiny"))
    picked = one_per_kind(tiny)
    assert [tiny.group(g).kind for g in picked] == ["offline", "online", "reference"]
    assert all(next(g.name for g in tiny.groups if g.kind == tiny.group(p).kind) == p
               for p in picked)
    assert main(["groups", "--profile", "tiny", "--one-per-kind"]) == 0
    assert capsys.readouterr().out.strip() == ",".join(picked)


def test_a_variant_runs_groups_again_on_its_task():
    """The authors' variant: each named group as <group>_authors, labelled with the suffix,
    on the authors' dataset, labeller and budget, its paper number its own; its groups come
    before the other groups on its task, and the comparison table lists references last."""
    grid = load_grid()
    base, mine = grid.group("otr10"), grid.group("otr10_authors")
    assert (mine.label, mine.learner, mine.task, mine.dataset, mine.labeller, mine.budget) == (
        f"{base.label}, authors' task", "iql", "authors", "authors-mixed-v1", "otr10-authors",
        "authors")
    assert grid.group("true_reward_authors").labeller == "true"  # not replaced: kept
    assert grid.group("constant_authors").budget == "authors_control"  # its own budget
    assert grid.group("expert_authors").label == "SurRoL's oracle, authors' task"
    assert grid.group("sac").paper_value is None and grid.group("sac_authors").paper_value == 0.79
    assert grid.group("zero_authors").task == "authors"
    names = [g.name for g in grid.groups]
    on_task = [n for n in names if grid.group(n).task == "authors"]
    assert on_task[:3] == ["otr10_authors", "otr1_authors", "true_reward_authors"]
    data = copy.deepcopy(grid_data())
    data["variants"].append({"name": "v2", "label": "second", "task": "authors",
                             "datasets": {"square-mixed-v1": "authors-low-v1"},
                             "groups": {"bc": {}, "zero": {"profiles": ["smoke"]}}})
    two = parse_grid(data)
    assert [g.name for g in two.groups if g.name.endswith("_v2")] == ["bc_v2", "zero_v2"]
    assert two.group("bc_v2").dataset == "authors-low-v1" and two.group("bc_v2").budget == (
        grid.group("bc").budget)
    assert two.group("zero_v2").profiles == ("smoke",)
    order = [n for n in (g.name for g in two.groups) if two.group(n).task == "authors"]
    at = order.index("expert_authors") + 1  # after the variant declared before it
    assert order[at:at + 3] == ["bc_v2", "zero_v2", "sac_dex_authors"]


def test_the_comparison_table_lists_reference_policies_last():
    grid = load_grid().for_profile(load_profile("libraries"))
    rows = [g for g in grid.groups if g.task == "authors"]
    kinds = [g.learner_kind.trains for g in rows]
    assert kinds.index(False) < kinds.index(True)  # the grid has a reference first
    summary = {"groups": {g.name: {"final": {"n": 1, "mean": 0.5, "std": 0.0, "iqm": 0.5},
                                   "final_step": 1, "final_full_length": 1.0} for g in rows},
               "anchors": {}}
    labels = [r[0] for r in comparison_rows(summary, grid, task="authors")]
    trained = [g.label for g in rows if g.learner_kind.trains]
    assert labels == trained + [g.label for g in rows if not g.learner_kind.trains]
