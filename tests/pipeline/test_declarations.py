"""Declarations in one place: a group's learner and reward source apart, per-group
hyper-parameters checked against the learner's dataclass, and the methods x regimes cross
product, followed from experiments.toml through specs, make, summary, tables and claims."""

import copy
import dataclasses
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from contract.dataset import REWARD_SOURCES
from env.evaluation import eval_record
from infra.jsonl import append_jsonl
from infra.paths import ROOT
from iql.registry import LEARNERS
from pipeline.analysis.claims import expand_regimes, judge
from pipeline.analysis.summary import build_summary
from pipeline.analysis.tables import regime_cells, regime_control_rows
from pipeline.grid import hyperparameters
from pipeline.grid.experiments import (
    EXPERIMENTS_FILE,
    GridError,
    load_grid,
    parse_grid,
)
from pipeline.grid.experiments import REWARD_SOURCES as GRID_REWARD_SOURCES
from pipeline.grid.profiles import load_profile
from pipeline.grid.stage_spec import spec_from_json
from pipeline.grid.stages import stages
from pipeline.run.makefile import makefile, write_specs
from tests.pipeline.test_grid import EXTRA as GRID_EXTRA

# test_grid's learner of its own package (cqltest) and dataset, with hyper-parameters, run as a
# method on a new regime.
EXTRA = GRID_EXTRA + """
[methods.cql]
label = "CQL-test"
learner = "cqltest"
labeller = "otr10"
hyperparameters = { alpha = 5.0, layers = [32, 32] }

[[regimes]]
name = "small"
label = "small data"
dataset = "square-tiny-v0"
budget = "regime"
methods = ["otr10", "constant", "cql"]
"""

CQL_REGISTRY = '''
import dataclasses

@dataclasses.dataclass(frozen=True)
class CQLConfig:
    alpha: float = 1.0
    layers: tuple = (256, 256)

    def __post_init__(self):
        if not 0 < self.alpha <= 100:
            raise ValueError(f"alpha must be in (0, 100], got {self.alpha}")

class Spec:
    config = CQLConfig

LEARNERS = {"cqltest": Spec()}
'''


@pytest.fixture()
def cql_grid(tmp_path, monkeypatch):
    package = tmp_path / "pkgs" / "cqltest"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "registry.py").write_text(CQL_REGISTRY)
    monkeypatch.syspath_prepend(str(tmp_path / "pkgs"))
    sys.modules.pop("cqltest", None)
    sys.modules.pop("cqltest.registry", None)
    data = tomllib.loads(EXPERIMENTS_FILE.read_text() + EXTRA)
    return data, parse_grid(data)


def _runs(directory, finals, method, steps=(0, 500, 1000)):
    for seed, final in enumerate(finals):
        records = [eval_record(method, seed, step, np.full(10, final * 500 * (k + 1) / len(steps)),
                               [500] * 10) for k, step in enumerate(steps)]
        append_jsonl(directory / f"seed{seed}.jsonl", records)


def test_a_new_learner_and_regime_flow_through_specs_make_summary_tables_and_claims(
        cql_grid, tmp_path):
    _, grid = cql_grid
    profile = load_profile("smoke")  # regime budget: 2 dataset replicates x seed 0
    assert "small" in grid.regimes
    small = [g for g in grid.groups if g.regime == "small"]
    assert [(g.name, g.method, g.label) for g in small] == [
        ("otr10_small", "otr10", "OTR + IQL (10 demos), small data"),
        ("constant_small", "constant", "IQL, constant reward, small data"),
        ("cql_small", "cql", "CQL-test, small data")]
    cql = grid.group("cql_small")
    assert (cql.learner, cql.rewards, cql.hyperparameters) == (
        "cqltest", "labels", (("alpha", 5.0), ("layers", [32, 32])))
    # specs: the learner, its reward source and its hyper-parameters, as arguments
    by_key = {s.key: s for s in stages(grid, profile)}
    run = by_key["run-cql_small-d1"]
    assert run.argv[:3] == ("-m", "cqltest", "train")
    assert ("--learner cqltest --rewards labels --seeds 0 --steps 1000 --eval-every 500 "
            "--eval-episodes 10 --alpha 5.0 --layers 32,32 --no-progress") in run.command
    assert run.inputs == ("data/smoke/square-tiny-v0-r1/labels-otr10.npz",)
    assert spec_from_json(run.to_json(), "x") == run
    assert "run-constant_small-d0" in by_key and "run-bc_small-d0" not in by_key
    # make reads the rules and runs the stage's spec
    folder = tmp_path / "rules"
    rules = tmp_path / "rules.mk"
    rules.write_text(makefile(grid, profile, folder=str(folder)))
    write_specs(folder, list(by_key.values()))
    wrapper = tmp_path / "Makefile"
    wrapper.write_text(f"PY = python\nsetup:\ninclude {rules}\n")
    dry = subprocess.run(["make", "-n", "-f", str(wrapper), run.targets[0]], cwd=ROOT,
                         capture_output=True, text=True)
    assert f"python -m pipeline.run.stage {folder}/{run.key}.json" in dry.stdout, dry.stderr
    assert f"python -m pipeline.run.stage {folder}/data-square-tiny-v0-r1.json" in dry.stdout
    # the hyper-parameters are within the learner's bounds; a regime without a methods
    # list runs every method, so CQL runs on the four regimes of the repository too (and
    # the repository's three online groups as DEX configures them are checked as well)
    assert hyperparameters.check_grid(grid) == 5 + 3
    # summary, regime table (one row per method: CQL does not take OTR's cell) and controls
    results = tmp_path / "results"
    for name, finals in (("otr10_small", (0.8, 0.84)), ("constant_small", (0.7, 0.72)),
                         ("cql_small", (0.6, 0.62))):
        for r, final in enumerate(finals):
            _runs(results / "runs" / name / f"d{r}", [final], grid.group(name).learner)
    summary, _ = build_summary("smoke", grid=grid, results=results)
    cells = regime_cells(summary, grid)
    assert cells["OTR + IQL (10 demos)"]["square-tiny-v0"]["mean"] == pytest.approx(0.82)
    assert cells["CQL-test"]["square-tiny-v0"]["mean"] == pytest.approx(0.61)
    rows = [r for r in regime_control_rows(summary, grid) if r[0] == "square-tiny-v0"]
    # each group on OTR's labels minus its own learner's controls: IQL's constant reward is
    # no control for CQL, which has none of its own here
    assert [r[1] for r in rows] == [
        "OTR + IQL (10 demos), small data − IQL, constant reward, small data"]
    # a claim over every declared regime reaches the new one and judges it
    claim = {"id": "cql_beats_constant", "text": "CQL beats a constant reward ({regime})",
             "kind": "greater", "a": "cql_{regime}", "b": "constant_{regime}",
             "regimes": "all", "paper": "-"}
    mine = [c for c in expand_regimes(claim, grid.regimes) if c["regime"] == "small"]
    assert [c["id"] for c in mine] == ["cql_beats_constant_small"]
    verdict = judge(mine[0], summary["groups"])["verdict"]
    assert verdict in ("holds", "does not hold", "inconclusive")
    assert judge(mine[0], summary["groups"])["verdict"] != "no results"


@pytest.mark.parametrize("value, message", [
    ({"alpha": -1.0}, "experiments.toml group cql_mixed: alpha must be in"),
    ({"beta": 2.0}, "'beta' is not a hyper-parameter of cqltest"),
])
def test_a_bad_hyperparameter_is_one_error_naming_the_group(cql_grid, value, message):
    data, _ = cql_grid
    data = copy.deepcopy(data)
    data["methods"]["cql"]["hyperparameters"] = value
    with pytest.raises(GridError, match=message):
        hyperparameters.check_grid(parse_grid(data))


def test_the_repository_grid_has_valid_hyperparameters_and_reward_sources():
    grid = load_grid()
    assert hyperparameters.check_grid(grid) >= 0
    assert GRID_REWARD_SOURCES == tuple(REWARD_SOURCES)
    for name, learner in grid.learners.items():
        if learner.kind == "offline" and learner.module == "iql":
            assert learner.rewards == LEARNERS[name].rewards, name
    with_iql = dataclasses.replace(grid.group("otr10"), hyperparameters=(("expectile", 1.5),))
    with pytest.raises(GridError, match="expectile"):
        hyperparameters.check_group(grid, with_iql)


def test_the_regimes_expand_into_the_compared_groups():
    grid = load_grid()
    names = [g.name for g in grid.groups if g.regime is not None]
    assert names == [f"{m}_{r}" for r in ("mixed", "medium", "low", "replay")
                     for m in ("otr10", "constant", "true_reward", "bc", "td3bc_otr10",
                               "td3bc_constant", "td3bc_true_reward")]
    low = grid.group("true_reward_low")
    assert (low.label, low.learner, low.labeller, low.rewards, low.dataset, low.budget) == (
        "IQL, true reward, low data", "iql", "true", "true", "square-low-v1", "regime")
    assert grid.group("bc_mixed").budget == "regime_mixed"


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["regimes"][0].update(methods=["nope"]), "unknown method 'nope'"),
    (lambda d: d["methods"]["otr10"].update(colour="red"), "unknown key 'colour'"),
    (lambda d: next(g for g in d["groups"] if g["name"] == "expert").update(
        hyperparameters={"x": 1}), "a reference policy has no hyperparameters"),
    (lambda d: d["groups"][0].update(hyperparameters={"x": {"y": 1}}), "must be a finite"),
    (lambda d: d["learners"]["iql"].update(rewards=["otr"]), "needs rewards"),
    (lambda d: d["groups"][0].update(learner="bc"), "cannot use a 'otr' labeller"),
])
def test_bad_declarations_are_named(edit, message):
    data = tomllib.loads(EXPERIMENTS_FILE.read_text())
    edit(data)
    with pytest.raises(GridError, match=message):
        parse_grid(data)


def test_a_claim_over_an_undeclared_regime_is_refused():
    claim = {"id": "x", "regimes": ["mixed", "huge"]}
    with pytest.raises(ValueError, match="'huge' is not a \\[\\[regimes\\]\\] row"):
        expand_regimes(claim, load_grid().regimes)
