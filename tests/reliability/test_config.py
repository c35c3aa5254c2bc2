"""Configuration files have closed sets of keys: a misspelt key is one error naming the
file, the table and the key (with the nearest known key), never silently ignored."""

from __future__ import annotations

import subprocess
import sys

import pytest

from infra.paths import ROOT
from pipeline.grid.experiments import GridError, load_grid
from pipeline.grid.profiles import load_profile
from pipeline.grid.stages import stages

EXPERIMENTS = (ROOT / "experiments.toml").read_text()
PROFILES = (ROOT / "profiles.toml").read_text()


@pytest.mark.parametrize("old, new, message", [
    ('budget = "headline"\n', 'bugdet = "headline"\n', "groups[otr10]: unknown key 'bugdet'; "
                                                       "did you mean 'budget'?"),
    ('name = "otr1"\n', 'name = "otr1"\nprofile = ["smoke"]\n',
     "groups[otr1]: unknown key 'profile'; did you mean 'profiles'?"),
    ('demos = 10\ndescription = "OTR with 10 demonstrations (the paper\'s setting)"',
     'demoss = 10\ndescription = "x"', "labellers.otr10: unknown key 'demoss'"),
    ('[learners.sac]\n', '[learners.sac]\nmodul = "x"\n', "learners.sac: unknown key 'modul'"),
    ('[datasets.square-low-v1]\n', '[datasets.square-low-v1]\nseed_ofset = 3\n',
     "datasets.square-low-v1: unknown key 'seed_ofset'"),
    ('\n[[groups]]\nname = "otr10"\n', '\n[learnerz.x]\nkind = "online"\n\n[[groups]]\nname = '
     '"otr10"\n', "experiments.toml: unknown key 'learnerz'; did you mean 'learners'?"),
])
def test_an_unknown_experiments_key_is_one_error(tmp_path, old, new, message):
    assert EXPERIMENTS.count(old) >= 1, old
    path = tmp_path / "experiments.toml"
    path.write_text(EXPERIMENTS.replace(old, new, 1))
    with pytest.raises(GridError, match="unknown key") as error:
        load_grid(path)
    assert message in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("old, new, message", [
    ("[tiny]\ndescription", "[tiny]\nsead = 1\ndescription", "[tiny]: unknown key 'sead'"),
    ("eval_episodes = 4\n", "evl_episodes = 4\n", "did you mean 'eval_episodes'?"),
    ("unlabeled = 10\n", "unlabled = 10\n", "did you mean 'unlabeled'?"),
    ('budgets.online = { seeds = "0-1", steps = 300',
     'budgets.online = { seeds = "0-1", stepz = 3, steps = 300',
     "[tiny] budgets.online: unknown key 'stepz'; did you mean 'steps'?"),
])
def test_an_unknown_profile_key_is_one_error(tmp_path, old, new, message):
    assert PROFILES.count(old) >= 1, old
    path = tmp_path / "profiles.toml"
    path.write_text(PROFILES.replace(old, new, 1))
    with pytest.raises(KeyError) as error:
        load_profile("tiny", path)
    assert message in str(error.value) and str(path) in str(error.value)


def test_a_duplicate_table_is_one_line_from_the_makefile_helpers(tmp_path):
    path = tmp_path / "profiles.toml"
    path.write_text(PROFILES + "\n[tiny]\ndescription = 'again'\n")
    with pytest.raises(KeyError) as error:
        load_profile("tiny", path)
    assert str(path) in str(error.value) and "\n" not in str(error.value)
    run = subprocess.run([sys.executable, "-m", "pipeline.grid.profiles", "nope", "description"],
                         cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 1 and run.stderr.startswith("error: unknown profile 'nope'")


@pytest.mark.parametrize("old, new, message", [
    ("eval_episodes = 4\n", "eval_episodes = -1\n", "eval_episodes must be an integer in"),
    ("experts = 10\nunlabeled = 10\neval_episodes = 4\n",
     "experts = 5000\nunlabeled = 10\neval_episodes = 4\n", "experts must be an integer in"),
    ("replay_steps = 1000\n", "replay_steps = -1\n", "replay_steps must be an integer in"),
    ("[tiny]\ndescription", "[tiny]\ncurves_against = \"standrd\"\ndescription",
     "curves_against names no profile"),
    ("[tiny]\ndescription", "[tiny]\nresumable = \"yes\"\ndescription",
     "resumable must be true or false"),
])
def test_a_profile_value_out_of_range_is_one_error_when_read(tmp_path, old, new, message):
    assert PROFILES.count(old) >= 1, old
    path = tmp_path / "profiles.toml"
    path.write_text(PROFILES.replace(old, new, 1))
    with pytest.raises(KeyError, match=message):
        load_profile("tiny", path)


@pytest.mark.parametrize("old, new, message", [
    ('mixture = "low-v1"\nseed_offset = 300', 'mixture = "lowest-v1"\nseed_offset = 300',
     "unknown mixture 'lowest-v1'"),
    ('kind = "constant"\nvalue = 1.0', 'kind = "constant"\nvalue = nan',
     "a constant labeller needs a finite numeric value"),
])
def test_an_experiments_value_is_checked_when_read(tmp_path, old, new, message):
    assert EXPERIMENTS.count(old) == 1, old
    path = tmp_path / "experiments.toml"
    path.write_text(EXPERIMENTS.replace(old, new))
    with pytest.raises(GridError, match=message):
        load_grid(path)


def test_rules_written_elsewhere_keep_their_spec_files_beside_them(tmp_path):
    """--out elsewhere: the spec files go beside the rules (not into build/grid/), the rules
    name them there, and spec files of stages the profile no longer has are removed
    (seed-chunk ones, which the launcher writes, are kept)."""
    from pipeline.run.makefile import write_makefile

    out = tmp_path / "rules" / "tiny.mk"
    folder = tmp_path / "rules" / "tiny"
    folder.mkdir(parents=True)
    (folder / "run-gone.json").write_text("stale\n")
    (folder / "run-otr10-seeds-7.json").write_text("a chunk of the launcher\n")
    write_makefile("tiny", out)
    text = out.read_text()
    assert f"{folder}/run-otr10.json" in text and "build/grid/tiny/" not in text
    assert (folder / "run-otr10.json").is_file() and (folder / "groups.tsv").is_file()
    assert not (folder / "run-gone.json").exists()
    assert (folder / "run-otr10-seeds-7.json").exists()


def test_a_collection_seed_past_the_seed_range_is_refused():
    profile = {**load_profile("tiny"), "data_seed": 900}
    with pytest.raises(GridError, match="past the largest episode seed block 999"):
        stages(load_grid(), profile)



def test_a_duplicate_experiments_table_is_one_line(tmp_path):
    path = tmp_path / "experiments.toml"
    path.write_text(EXPERIMENTS + '\n[tasks.square]\ntrajectory = "square"\n')
    with pytest.raises(GridError) as error:
        load_grid(path)
    assert "not valid TOML" in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("old, new", [
    ('\n[[groups]]\nname = "otr10"\n', '\n[[groups]]\nname = "../otr10"\n'),
    ('\n[[groups]]\nname = "otr10"\n', '\n[[groups]]\nname = "-otr10"\n'),
    ('\n[[groups]]\nname = "otr10"\n', '\n[[groups]]\nname = "otr\u00e910"\n'),
    ("[datasets.square-low-v1]\n", "[datasets.\"..\"]\n"),
    ("[datasets.square-low-v1]\n", "[datasets.\"a/b\"]\n"),
    ("[labellers.otr10]\n", "[labellers.\"$(x)\"]\n"),
])
def test_grid_names_must_be_safe_path_components(tmp_path, old, new):
    """Names of the grid become folders, make targets and arguments: `..`, a slash, a leading
    dash, a shell character or a non-ASCII letter is refused when the grid is read."""
    assert EXPERIMENTS.count(old) >= 1, old
    path = tmp_path / "experiments.toml"
    path.write_text(EXPERIMENTS.replace(old, new, 1))
    with pytest.raises(GridError, match="may hold only ASCII letters") as error:
        load_grid(path)
    assert "\n" not in str(error.value)
