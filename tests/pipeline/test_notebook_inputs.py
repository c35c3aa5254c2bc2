"""Roles named once in experiments.toml, and what each notebook reads declared once
(notebooks/inputs.toml): its make rule lists the files, and the notebook opens them from
there."""

import tomllib
from pathlib import Path

import pytest

from infra.paths import ROOT
from pipeline.grid.experiments import EXPERIMENTS_FILE, GridError, load_grid, parse_grid
from pipeline.grid.profiles import load_profile
from pipeline.publish.notebook_inputs import declarations, notebook_rules, resolve
from pipeline.run.makefile import makefile

NOTEBOOKS = sorted(p.stem for p in (ROOT / "notebooks").glob("[0-9][0-9]_*.py"))


def test_every_notebook_declares_what_it_reads():
    assert sorted(declarations()) == NOTEBOOKS


def test_declared_files_reach_the_rules_and_the_notebook():
    grid, profile = load_grid(), load_profile("tiny")
    files = resolve(grid, profile, "02_otr_rewards")
    assert files["headline.labels"] == "data/tiny/square-mixed-v1/labels-otr10.npz"
    assert files["headline.label_stats"] == "results/tiny/labels/square-mixed-v1/otr10.json"
    text = makefile(grid, profile)
    rule = next(line for line in text.splitlines()
                if line.startswith("results/tiny/notebooks/02_otr_rewards.ipynb:"))
    for name in ("headline.labels", "headline.label_stats", "headline.experts"):
        assert files[name] in rule
    tracking = next(line for line in text.splitlines()
                    if line.startswith("results/tiny/notebooks/04_tracking_evolution.ipynb:"))
    assert tracking.endswith("build/stamps/tiny/otr10.done")  # waits for the headline run
    # every declared file is made by a stage of the profile (so make can make it)
    made = {t for line in text.splitlines() if " | setup" in line or ": |" in line
            for t in line.replace(" &:", " :").split(" :", 1)[0].split()}
    for notebook in declarations():
        for name, file in resolve(grid, profile, notebook).items():
            if name != "summary" and not name.endswith(".run"):
                assert file in made, (notebook, file)


def test_a_profile_without_the_role_gets_no_notebook_rule():
    grid = load_grid()
    extended = load_profile("extended")  # no headline group
    assert notebook_rules(grid, extended) == []


def test_notebooks_open_no_data_path_of_their_own_and_type_no_group_name():
    for path in (ROOT / "notebooks").glob("[0-9][0-9]_*.py"):
        text = path.read_text()
        assert "data_dir(" not in text, path.name
        assert '"otr10"' not in text and '"otr1"' not in text, path.name
        for line in text.splitlines():
            if "results_dir(profile) /" in line:
                assert '"summary.json"' in line, (path.name, line)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["roles"].update(star="otr10"), "unknown role 'star'"),
    (lambda d: d["roles"].update(headline="nope"), "which is not a group"),
    (lambda d: d["roles"].pop("one_demo"), "no group plays 'one_demo'"),
])
def test_bad_roles_are_named(edit, message):
    data = tomllib.loads(EXPERIMENTS_FILE.read_text())
    edit(data)
    with pytest.raises(GridError, match=message):
        parse_grid(data)


def test_a_bad_declaration_is_one_error_naming_the_file(tmp_path: Path):
    bad = tmp_path / "inputs.toml"
    bad.write_text('["01_environment"]\nreads = ["pictures:headline"]\nmakes = []\n')
    with pytest.raises(GridError, match="expected <kind>:<role>"):
        declarations(bad)
    bad.write_text('["01_environment"]\nreads = ["dataset:villain"]\nmakes = []\n')
    with pytest.raises(GridError, match="no role 'villain'"):
        resolve(load_grid(), load_profile("tiny"), "01_environment", bad)
    bad.write_text('["01_environment"]\nreads = []\n')
    with pytest.raises(GridError, match="must hold reads"):
        declarations(bad)
    bad.write_text('["01_environment"]\nreads = []\nmakes = ["figures/../x"]\n')
    with pytest.raises(GridError, match="expected figures/<name>"):
        declarations(bad)


def test_a_notebook_may_write_only_what_it_declares(monkeypatch):
    from pipeline.publish.notebook_inputs import NOTEBOOK_ENV, check_declared_output

    check_declared_output("figures", "anything")  # outside a notebook: not checked
    monkeypatch.setenv(NOTEBOOK_ENV, "05_demo_count")
    check_declared_output("figures", "demo_count")
    with pytest.raises(GridError, match="05_demo_count writes figures/scene"):
        check_declared_output("figures", "scene")
