"""The experiment grid (experiments.toml) and the make rules that follow from it.

`python -m pipeline.grid makefile --profile P` writes build/grid/P.mk, which the Makefile
includes, and one command file per stage under build/grid/P/ (rewritten only when the
command changes, so a stage reruns when its own settings change and not otherwise).
`python -m pipeline.grid groups --profile P` lists the profile's groups.

Standard library only: the Makefile runs this module with the system Python.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from infra.paths import ROOT, results_dir
from infra.seeds import MAX_SEED, parse_seed_list
from pipeline.profiles import PROFILES_FILE, ConfigError, load_profile, nearest, unknown_keys

EXPERIMENTS_FILE = ROOT / "experiments.toml"
LEARNER_KINDS = ("offline", "online", "reference")
LABELLER_KINDS = ("otr", "constant", "env", "none")
LABEL_STAGE_KINDS = ("otr", "constant")  # labellers that write labels-<name>.npz
# The options a [tasks.<name>] row may set and their values: a copy of env/task.py's
# TASK_OPTIONS (this module may not import env; tests/pipeline/test_grid.py checks they
# agree). Every stage that runs the environment gets a row's options as --<option> <value>.
TASK_OPTIONS: dict[str, tuple[str, ...]] = {
    "trajectory": ("square", "spline", "authors_square"),
    "start": ("random", "first"),
    "reward": ("paper", "surrol"),
    "termination": ("centre", "surrol"),
    "expert": ("ibvs", "surrol"),
    "observation": ("replica", "surrol"),
    "roll": ("level", "surrol"),
}
TRAJECTORIES = TASK_OPTIONS["trajectory"]
DATASET_SOURCES = ("mixture", "replay")  # env collect --mixture | baselines replay <learner>
# The options of `otr label` a labeller's `options` may set (the stage sets --experts,
# --dataset and --out itself; a test checks them against otr's parser).
OTR_LABEL_OPTIONS = ("--preset", "--alpha", "--beta", "--normalize-beta-by-dim",
                     "--no-normalize-beta-by-dim", "--epsilon", "--iterations", "--tolerance",
                     "--check-every", "--cost", "--cosine-ridge", "--standardize",
                     "--no-standardize", "--use-actions", "--no-use-actions",
                     "--absorb-threshold", "--chunk-size", "--workers", "--pad-multiple",
                     "--dtype", "--features")
# The behaviour mixtures of env/behaviour.py (MIXTURES; a test checks they agree).
MIXTURE_NAMES = ("mixed-v1", "medium-v1", "low-v1")
REPLAY_COMMAND = "$(PY) -m baselines replay"
MAX_REPLICATES = 50  # replicate r of a dataset is collected with data_seed + seed_offset + r


class GridError(ValueError):
    """An experiments.toml or profiles.toml entry that does not fit the grid."""


@dataclass(frozen=True)
class Budget:
    """Seeds, steps and evaluation cadence of one named budget of a profile."""

    name: str
    seeds: str
    steps: int | None = None
    eval_every: int | None = None
    datasets: int = 1  # independently generated dataset replicates (offline groups)
    seeds_per_stage: int | None = None  # resumable profiles: seeds trained by one stage
    steps_per_stage: int | None = None  # resumable profiles: steps one stage trains
    distinct_seeds: bool = False  # dataset replicates train (and evaluate) seeds of their own

    @property
    def seed_list(self) -> list[int]:
        return parse_seed_list(self.seeds)

    def replicate_seeds(self, replicate: int | None) -> list[int]:
        """The training seeds of dataset replicate r: the budget's seeds, or, with
        `distinct_seeds`, the budget's seeds shifted by r x (largest + 1), so that no two
        replicates share a training seed or its evaluation episodes."""
        seeds = self.seed_list
        if not self.distinct_seeds or not replicate:
            return seeds
        return [s + replicate * (max(seeds) + 1) for s in seeds]

    def stage_ends(self) -> list[int | None]:
        """The step each successive stage of one run trains to ([None]: one stage, to the
        end of the budget)."""
        if self.steps_per_stage is None or self.steps is None:
            return [None]
        ends = list(range(self.steps_per_stage, self.steps, self.steps_per_stage))
        return [*ends, self.steps]


@dataclass(frozen=True)
class Group:
    """One compared setting: a learner on a dataset with a labeller, or on a task online."""

    name: str
    label: str
    learner: str
    kind: str
    task: str
    budget: str
    dataset: str | None = None
    labeller: str | None = None
    profiles: tuple[str, ...] | None = None  # the profiles that run it (None: every one)

    @property
    def run_dir(self) -> str:
        """Folder of the group's runs, relative to results/<profile>/. `baselines` writes
        <out>/<learner>/, so an online or reference group not named after its learner gets
        --out runs/<name> and its runs land in runs/<name>/<learner>/."""
        if self.kind != "offline" and self.name != self.learner:
            return f"runs/{self.name}/{self.learner}"
        return f"runs/{self.name}"

    @property
    def baselines_out(self) -> str:
        """The --out folder of an online or reference group, relative to results/<profile>/."""
        return "runs" if self.name == self.learner else f"runs/{self.name}"


@dataclass(frozen=True)
class Grid:
    """The validated contents of experiments.toml."""

    tasks: dict[str, dict]
    datasets: dict[str, dict]
    labellers: dict[str, dict]
    learners: dict[str, dict]
    groups: tuple[Group, ...]
    diagnostics: tuple[tuple[str, str], ...] = ()  # (dataset, labeller) labelled only

    def for_profile(self, profile: str | dict) -> Grid:
        """The grid with only the groups that `profile` (a name, or a loaded profile) runs: a
        group's `profiles` row, and the profile's own `groups` list where it has one."""
        if isinstance(profile, str):
            profile = load_profile(profile)
        name, listed = profile["name"], profile.get("groups")
        kept = tuple(g for g in self.groups if g.profiles is None or name in g.profiles)
        if listed is None:
            return dataclasses.replace(self, groups=kept)
        if not (isinstance(listed, list) and listed and all(isinstance(x, str) for x in listed)):
            raise GridError(f"profile {name!r}: groups must be a non-empty list of group names")
        runnable = {g.name for g in kept}
        unknown = [x for x in listed if x not in runnable]
        if unknown:
            raise GridError(f"profile {name!r} lists groups it cannot run: {', '.join(unknown)} "
                            "(not in experiments.toml, or excluded by their profiles row)")
        return dataclasses.replace(self, groups=tuple(g for g in kept if g.name in listed))

    def group(self, name: str) -> Group:
        for g in self.groups:
            if g.name == name:
                return g
        raise KeyError(f"no group {name!r} in the experiment grid")

    def labelled_datasets(self) -> list[tuple[str, str]]:
        """(dataset, labeller) pairs of the offline groups (in group order), then those labelled
        for diagnostics only, without repeats."""
        pairs: list[tuple[str, str]] = []
        wanted = [(g.dataset, g.labeller) for g in self.groups if g.kind == "offline"]
        for pair in [*wanted, *self.diagnostics]:
            if pair not in pairs:
                pairs.append(pair)  # type: ignore[arg-type]
        return pairs

    def used_datasets(self) -> list[str]:
        return list(dict.fromkeys(d for d, _ in self.labelled_datasets()))

    def replicates(self, profile: dict) -> dict[tuple[str, str], int]:
        """Dataset replicates each (dataset, labeller) pair needs in `profile`: the most any
        offline group using it asks for (1 for pairs labelled for diagnostics only)."""
        counts = dict.fromkeys(self.labelled_datasets(), 1)
        for g in self.groups:
            if g.kind == "offline":
                pair = (g.dataset, g.labeller)
                counts[pair] = max(counts[pair], budget(profile, g.budget).datasets)  # type: ignore[index]
        return counts

    def dataset_replicates(self, profile: dict) -> dict[str, int]:
        """Replicates of each used dataset in `profile`."""
        out: dict[str, int] = {}
        for (dataset, _), n in self.replicates(profile).items():
            out[dataset] = max(out.get(dataset, 1), n)
        return out


def replicate_name(dataset: str, replicate: int) -> str:
    """Name of replicate r of a dataset: the dataset's own name for r = 0, else `<name>-r<r>`."""
    return dataset if replicate == 0 else f"{dataset}-r{replicate}"


def _require(table: dict, key: str, where: str) -> object:
    if key not in table:
        raise GridError(f"{where}: missing key {key!r}")
    return table[key]


def _name_ok(name: str, where: str) -> None:
    if not name or not all(c.isalnum() or c in "-_" for c in name):
        raise GridError(f"{where}: name {name!r} may hold only letters, digits, - and _")


def _kind(table: dict, where: str, kinds: tuple[str, ...]) -> str:
    """The checked name and `kind` of one labeller or learner row."""
    _name_ok(where.split(".", 1)[1], where)
    kind = _require(table, "kind", where)
    if kind not in kinds:
        raise GridError(f"{where}: kind must be one of {kinds}")
    return str(kind)


# The closed sets of keys of experiments.toml's tables (a task row's options are
# TASK_OPTIONS and `description`).
GRID_KEYS = {
    "": ("tasks", "datasets", "labellers", "learners", "groups", "diagnostics"),
    "datasets": ("task", "mixture", "source", "learner", "seed_offset", "description"),
    "labellers": ("kind", "demos", "options", "value", "description"),
    "learners": ("kind", "module", "variants", "description"),
    "groups": ("name", "label", "learner", "dataset", "labeller", "task", "budget",
               "profiles"),
    "diagnostics": ("dataset", "labeller"),
}


def _closed(table: object, section: str, where: str) -> None:
    """GridError naming the first unknown key of one experiments.toml table."""
    if not isinstance(table, dict):
        raise GridError(f"{where}: not a table")
    try:
        unknown_keys(table, GRID_KEYS[section], where)
    except ConfigError as error:
        raise GridError(str(error)) from None


def parse_grid(data: dict) -> Grid:
    """Check every key and every reference between the tables; GridError naming the entry
    otherwise."""
    _closed(data, "", "experiments.toml")
    for section in ("tasks", "datasets", "labellers", "learners"):
        if not isinstance(data.get(section, {}), dict):
            raise GridError(f"experiments.toml: [{section}] must hold named tables")
        for name, row in data.get(section, {}).items():
            if section == "tasks":
                if not isinstance(row, dict):
                    raise GridError(f"tasks.{name}: not a table")
                continue  # its options are checked below, against TASK_OPTIONS
            _closed(row, section, f"experiments.toml {section}.{name}")
    for section in ("groups", "diagnostics"):
        rows = data.get(section, [])
        if not isinstance(rows, list):
            raise GridError(f"experiments.toml: {section} must be [[{section}]] rows")
        for i, row in enumerate(rows):
            label = row.get("name", i) if isinstance(row, dict) else i
            _closed(row, section, f"experiments.toml {section}[{label}]")
    tasks = data.get("tasks", {})
    datasets = data.get("datasets", {})
    labellers = data.get("labellers", {})
    learners = data.get("learners", {})
    for name, task in tasks.items():
        _name_ok(name, f"tasks.{name}")
        if task.get("trajectory") not in TRAJECTORIES:
            raise GridError(f"tasks.{name}: trajectory must be one of {TRAJECTORIES}")
        for key, value in task.items():
            if key == "description":
                continue
            if key not in TASK_OPTIONS:
                raise GridError(f"tasks.{name}: unknown option {key!r} (known: "
                                f"{', '.join(TASK_OPTIONS)})")
            if value not in TASK_OPTIONS[key]:
                raise GridError(f"tasks.{name}: {key} must be one of {TASK_OPTIONS[key]}")
    for name, ds in datasets.items():
        _name_ok(name, f"datasets.{name}")
        if _require(ds, "task", f"datasets.{name}") not in tasks:
            raise GridError(f"datasets.{name}: unknown task {ds['task']!r}")
        source = ds.get("source", "mixture")
        if source not in DATASET_SOURCES:
            raise GridError(f"datasets.{name}: source must be one of {DATASET_SOURCES}")
        if source == "mixture":
            mixture = _require(ds, "mixture", f"datasets.{name}")
            if mixture not in MIXTURE_NAMES:
                raise GridError(f"datasets.{name}: unknown mixture {mixture!r} (known: "
                                f"{', '.join(MIXTURE_NAMES)})")
        else:
            online = str(_require(ds, "learner", f"datasets.{name}"))
            if learners.get(online, {}).get("kind") != "online":
                raise GridError(f"datasets.{name}: a replay dataset needs an online learner, "
                                f"got {online!r}")
        offset = _require(ds, "seed_offset", f"datasets.{name}")
        if not isinstance(offset, int) or not 0 <= offset <= 900:
            raise GridError(f"datasets.{name}: seed_offset must be an integer in [0, 900]")
    offsets = [ds["seed_offset"] for ds in datasets.values()]
    if len(set(offsets)) != len(offsets):  # replicates are checked per profile (stages)
        raise GridError("datasets must have distinct seed_offset values (disjoint episode seeds)")
    for name, lab in labellers.items():
        kind = _kind(lab, f"labellers.{name}", LABELLER_KINDS)
        if kind == "otr" and not (isinstance(lab.get("demos"), int) and lab["demos"] >= 1):
            raise GridError(f"labellers.{name}: an otr labeller needs demos >= 1")
        options = lab.get("options", [])
        if kind == "otr" and not (isinstance(options, list) and all(
                isinstance(o, str) and o and all(c.isalnum() or c in "-_.=," for c in o)
                for o in options) and (not options or options[0].startswith("--"))):
            raise GridError(f"labellers.{name}: options must be a list of otr label options "
                            "and values (letters, digits, - _ . = ,)")
        for option in (o.split("=", 1)[0] for o in options if o.startswith("--")):
            if option not in OTR_LABEL_OPTIONS:
                raise GridError(f"labellers.{name}: unknown otr label option {option!r}"
                                f"{nearest(option, OTR_LABEL_OPTIONS)}")
        if kind == "constant" and (not isinstance(lab.get("value"), int | float)
                                   or isinstance(lab.get("value"), bool)
                                   or not math.isfinite(lab["value"])):
            raise GridError(f"labellers.{name}: a constant labeller needs a finite numeric "
                            "value")
    for name, learner in learners.items():
        if _kind(learner, f"learners.{name}", LEARNER_KINDS) == "offline":
            _require(learner, "module", f"learners.{name}")
            if not learner.get("variants"):
                raise GridError(f"learners.{name}: an offline learner needs variants")
    groups = []
    for i, row in enumerate(data.get("groups", [])):
        where = f"groups[{i}]"
        name = str(_require(row, "name", where))
        _name_ok(name, where)
        where = f"group {name}"
        learner = str(_require(row, "learner", where))
        if learner not in learners:
            raise GridError(f"{where}: unknown learner {learner!r}")
        kind = learners[learner]["kind"]
        dataset = labeller = None
        if kind == "offline":
            dataset = str(_require(row, "dataset", where))
            labeller = str(_require(row, "labeller", where))
            if dataset not in datasets:
                raise GridError(f"{where}: unknown dataset {dataset!r}")
            if labeller not in labellers:
                raise GridError(f"{where}: unknown labeller {labeller!r}")
            if labellers[labeller]["kind"] not in learners[learner]["variants"]:
                raise GridError(f"{where}: learner {learner!r} cannot use a "
                                f"{labellers[labeller]['kind']!r} labeller")
            task = datasets[dataset]["task"]
            if "task" in row and row["task"] != task:
                raise GridError(f"{where}: task {row['task']!r} differs from its dataset's")
        else:
            task = str(_require(row, "task", where))
            if task not in tasks:
                raise GridError(f"{where}: unknown task {task!r}")
        profiles = row.get("profiles")
        if profiles is not None and not (isinstance(profiles, list) and profiles and all(
                isinstance(x, str) for x in profiles)):
            raise GridError(f"{where}: profiles must be a non-empty list of profile names")
        groups.append(Group(name=name, label=str(row.get("label", name)), learner=learner,
                            kind=kind, task=task, budget=str(_require(row, "budget", where)),
                            dataset=dataset, labeller=labeller,
                            profiles=None if profiles is None else tuple(profiles)))
    names = [g.name for g in groups]
    if len(set(names)) != len(names):
        raise GridError(f"group names repeat: {sorted({n for n in names if names.count(n) > 1})}")
    if not groups:
        raise GridError("the grid declares no groups")
    diagnostics = []
    for i, row in enumerate(data.get("diagnostics", [])):
        where = f"diagnostics[{i}]"
        dataset, labeller = _require(row, "dataset", where), _require(row, "labeller", where)
        if dataset not in datasets or labeller not in labellers:
            raise GridError(f"{where}: unknown dataset or labeller ({dataset}, {labeller})")
        if labellers[labeller]["kind"] not in LABEL_STAGE_KINDS:
            raise GridError(f"{where}: labeller {labeller!r} writes no labels to diagnose")
        diagnostics.append((str(dataset), str(labeller)))
    return Grid(tasks, datasets, labellers, learners, tuple(groups), tuple(diagnostics))


def load_grid(path: Path = EXPERIMENTS_FILE) -> Grid:
    """The grid of `path`, validated."""
    try:
        with Path(path).open("rb") as handle:
            data = tomllib.load(handle)
    except tomllib.TOMLDecodeError as error:
        raise GridError(f"{path}: not valid TOML ({error})") from None
    return parse_grid(data)


def budget(profile: dict, name: str) -> Budget:
    """Budget `name` of a loaded profile; GridError if the profile lacks it."""
    table = profile.get("budgets", {}).get(name)
    if table is None:
        raise GridError(f"profile {profile['name']!r} has no budget {name!r}")
    where = f"profile {profile['name']!r} budget {name!r}"
    try:
        b = Budget(name=name, seeds=str(table["seeds"]), steps=table.get("steps"),
                   eval_every=table.get("eval_every"), datasets=table.get("datasets", 1),
                   seeds_per_stage=table.get("seeds_per_stage"),
                   steps_per_stage=table.get("steps_per_stage"),
                   distinct_seeds=table.get("distinct_seeds", False))
        b.seed_list  # noqa: B018 - validates the seed list
    except (KeyError, ValueError) as error:
        raise GridError(f"{where}: {error}") from None
    for key in ("seeds_per_stage", "steps_per_stage"):
        value = getattr(b, key)
        if value is None:
            continue
        if not profile.get("resumable", False):
            raise GridError(f"{where}: {key} needs a resumable profile (resumable = true)")
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise GridError(f"{where}: {key} must be an integer >= 1")
    if not isinstance(b.distinct_seeds, bool):
        raise GridError(f"{where}: distinct_seeds must be true or false")
    if b.distinct_seeds and max(b.replicate_seeds(b.datasets - 1)) > MAX_SEED:
        raise GridError(f"{where}: distinct_seeds over {b.datasets} replicates goes past seed "
                        f"{MAX_SEED}")
    if b.steps_per_stage is not None and (b.steps is None or b.eval_every is None
                                          or b.steps_per_stage % b.eval_every):
        raise GridError(f"{where}: steps_per_stage must be a multiple of eval_every (each "
                        "stage ends on an evaluation)")
    if not isinstance(b.datasets, int) or not 1 <= b.datasets <= MAX_REPLICATES:
        raise GridError(f"profile {profile['name']!r} budget {name!r}: datasets must be an "
                        f"integer in [1, {MAX_REPLICATES}]")
    for key in ("steps", "eval_every"):
        value = getattr(b, key)
        if value is not None and (not isinstance(value, int) or value < 1):
            raise GridError(f"profile {profile['name']!r} budget {name!r}: {key} must be >= 1")
    return b


# ---------------------------------------------------------------------------------------
# Stages and make rules

@dataclass(frozen=True)
class Stage:
    """One make rule: targets, prerequisites, the command that makes them."""

    key: str  # names the command file build/grid/<profile>/<key>.cmd
    targets: tuple[str, ...]
    prerequisites: tuple[str, ...]
    recipe: tuple[str, ...]
    command: str  # the settings that decide freshness (written to the command file)
    # run stages only: what they train, where
    group: str | None = None
    replicate: int | None = None  # dataset replicate (None: the group has one dataset)
    seeds: tuple[int, ...] = ()  # the seeds this stage trains or evaluates
    chunk: bool = False  # the seeds are a chunk of the budget's (runs/<...>/seeds-a-b/)
    stop_at: int | None = None  # the step the stage trains to before the budget's end
    steps: int | None = None  # the steps this stage trains (from the previous stage's end)
    run_dir: str | None = None  # the folder holding its records
    once: bool = False  # made only when missing (the committed inputs of a resumable profile)


def task_arguments(task: dict) -> str:
    """The options of a task row as command-line arguments, in TASK_OPTIONS order."""
    return " ".join(f"--{key} {task[key]}" for key in TASK_OPTIONS if key in task)


def _sources(*packages: str) -> str:
    return " ".join(f"$(wildcard {p}/*.py)" for p in ("infra", "contract", *packages))


def dataset_dir(profile: dict, dataset: str) -> str:
    """Where a dataset replicate and its labels live: data/<profile>/<dataset> (made by every
    checkout), or, in a resumable profile, results/<profile>/data/<dataset>: committed with
    the runs, since a run resumed in another sitting must train on the very files it started
    on (OTR labels made on another CPU differ in their last bits)."""
    p = profile["name"]
    if profile.get("resumable", False):
        return f"results/{p}/data/{dataset}"
    return f"data/{p}/{dataset}"


def experts_file(grid: Grid, profile: dict, dataset: str, labeller: str,
                 replicate: int = 0) -> str:
    """The demonstrations an OTR labeller uses: all of them, or a best-k subset."""
    d = dataset_dir(profile, replicate_name(dataset, replicate))
    demos = grid.labellers[labeller]["demos"]
    if demos > profile["experts"]:
        raise GridError(f"labeller {labeller!r} wants {demos} demos; profile "
                        f"{profile['name']!r} collects {profile['experts']}")
    return f"{d}/experts.npz" if demos == profile["experts"] else f"{d}/experts-{demos}.npz"


def labelled_file(grid: Grid, profile: dict, dataset: str, labeller: str,
                  replicate: int = 0) -> str:
    """The dataset file an offline learner reads for (dataset replicate, labeller)."""
    d = dataset_dir(profile, replicate_name(dataset, replicate))
    if grid.labellers[labeller]["kind"] in LABEL_STAGE_KINDS:
        return f"{d}/labels-{labeller}.npz"
    return f"{d}/unlabeled.npz"  # the true reward is stored with the data; none needs none


def stamp(profile: str, group: str) -> str:
    """Untracked marker of a finished run stage (a fresh clone has none, so every run
    stage reruns there)."""
    return f"build/stamps/{profile}/{group}"


def dataset_seed(grid: Grid, profile: dict, dataset: str, replicate: int) -> int:
    """The collection seed of replicate r: data_seed + seed_offset + r."""
    return profile["data_seed"] + grid.datasets[dataset]["seed_offset"] + replicate


def _check_disjoint_seeds(grid: Grid, profile: dict) -> None:
    seen: dict[int, str] = {}
    for ds, n in grid.dataset_replicates(profile).items():
        for r in range(n):
            seed = dataset_seed(grid, profile, ds, r)
            if seed > MAX_SEED:
                raise GridError(f"dataset {replicate_name(ds, r)} of profile "
                                f"{profile['name']!r} would be collected with seed {seed}, past "
                                f"the largest episode seed block {MAX_SEED} (data_seed + "
                                "seed_offset + replicate)")
            if seed in seen:
                raise GridError(f"dataset {replicate_name(ds, r)} and {seen[seed]} share "
                                f"collection seed {seed}")
            seen[seed] = replicate_name(ds, r)


def data_stage(grid: Grid, profile: dict, ds: str, replicate: int) -> Stage:
    """Collect replicate r of dataset `ds` (demonstrations and unlabeled trajectories)."""
    p = profile["name"]
    name = replicate_name(ds, replicate)
    d = dataset_dir(profile, name)
    row = grid.datasets[ds]
    options = task_arguments(grid.tasks[row["task"]])
    seed = dataset_seed(grid, profile, ds, replicate)
    if row.get("source", "mixture") == "mixture":
        cmd = (f"$(PY) -m env collect --out {d} --seed {seed} --experts {profile['experts']} "
               f"--unlabeled {profile['unlabeled']} {options} --mixture {row['mixture']}")
        sources = _sources("env")
    else:
        if "replay_steps" not in profile:
            raise GridError(f"profile {p!r} lacks replay_steps (dataset {ds} is a replay)")
        cmd = (f"{REPLAY_COMMAND} {row['learner']} --seed {seed} "
               f"--steps {profile['replay_steps']} --experts {profile['experts']} "
               f"{options} --out {d}")
        sources = _sources("baselines", "env")
    keep = f"results/{p}/datasets/{name}"
    return Stage(key=f"data-{name}", targets=(f"{d}/experts.npz", f"{d}/unlabeled.npz"),
                 prerequisites=(sources,),
                 recipe=(f"rm -rf {d}", cmd, f"mkdir -p {keep}",
                         f"cp {d}/experts.json {d}/unlabeled.json {keep}/"),
                 command=cmd)


def label_stage(grid: Grid, profile: dict, ds: str, lab: str, replicate: int) -> Stage:
    """Label replicate r of dataset `ds` with labeller `lab` (OTR or a constant)."""
    p = profile["name"]
    name = replicate_name(ds, replicate)
    d = dataset_dir(profile, name)
    target = labelled_file(grid, profile, ds, lab, replicate)
    if grid.labellers[lab]["kind"] == "otr":
        experts = experts_file(grid, profile, ds, lab, replicate)
        options = "".join(f" {o}" for o in grid.labellers[lab].get("options", []))
        cmd = (f"$(PY) -m otr label --experts {experts} --dataset {d}/unlabeled.npz "
               f"--out {target}{options}")
        prereqs: tuple[str, ...] = (experts, f"{d}/unlabeled.npz", _sources("otr", "env"))
    else:
        cmd = (f"$(PY) -m env relabel --data {d}/unlabeled.npz "
               f"--constant {grid.labellers[lab]['value']} --out {target}")
        prereqs = (f"{d}/unlabeled.npz", _sources("env"))
    keep = f"results/{p}/labels/{name}"
    return Stage(key=f"label-{name}-{lab}", targets=(target,), prerequisites=prereqs,
                 recipe=(cmd, f"mkdir -p {keep}",
                         f"cp {target.removesuffix('.npz')}.json {keep}/{lab}.json"),
                 command=cmd)


MINARI_NAMESPACE = "activetrack"


def export_stage(profile: dict, ds: str) -> Stage:
    """Export replicate 0 of dataset `ds` as Minari datasets under data/<profile>/minari/
    (env.minari_export): activetrack/<name>/{expert,unlabeled}-v<N>."""
    p = profile["name"]
    d = dataset_dir(profile, ds)
    root = f"data/{p}/minari"
    base, _, version = ds.rpartition("-v")
    if not base or not version.isdigit():
        raise GridError(f"dataset {ds!r}: a Minari export needs a name ending in -v<N>")
    cmd = (f"$(PY) -m env.minari_export --data {d} --name {MINARI_NAMESPACE}/{ds} "
           f"--out {root}")
    targets = tuple(f"{root}/{MINARI_NAMESPACE}/{base}/{part}-v{version}/data/metadata.json"
                    for part in ("expert", "unlabeled"))
    return Stage(key=f"minari-{ds}", targets=targets,
                 prerequisites=(f"{d}/experts.npz", f"{d}/unlabeled.npz", "env/minari_export.py"),
                 recipe=(cmd,), command=cmd)


def stages(grid: Grid, profile: dict) -> list[Stage]:
    """Every stage of `profile`, in dependency order. In a resumable profile the datasets,
    demo subsets and labels are made once and committed (Stage.once)."""
    return [dataclasses.replace(s, once=True) if profile.get("resumable", False)
            and s.key.startswith(("data-", "subset-", "label-")) else s
            for s in _stages(grid, profile)]


def _stages(grid: Grid, profile: dict) -> list[Stage]:
    grid = grid.for_profile(profile)
    _check_disjoint_seeds(grid, profile)
    out: list[Stage] = []
    pairs = grid.replicates(profile)
    for ds, n in grid.dataset_replicates(profile).items():
        for r in range(n):
            out.append(data_stage(grid, profile, ds, r))
            d = dataset_dir(profile, replicate_name(ds, r))
            subsets = sorted({grid.labellers[lab]["demos"] for (ds2, lab), m in pairs.items()
                              if ds2 == ds and r < m and grid.labellers[lab]["kind"] == "otr"
                              and grid.labellers[lab]["demos"] < profile["experts"]})
            for k in subsets:
                cmd = (f"$(PY) -m env subset --data {d}/experts.npz --best {k} "
                       f"--out {d}/experts-{k}.npz")
                out.append(Stage(key=f"subset-{replicate_name(ds, r)}-{k}",
                                 targets=(f"{d}/experts-{k}.npz",),
                                 prerequisites=(f"{d}/experts.npz",), recipe=(cmd,),
                                 command=cmd))
    for (ds, lab), n in pairs.items():
        if grid.labellers[lab]["kind"] in LABEL_STAGE_KINDS:
            out += [label_stage(grid, profile, ds, lab, r) for r in range(n)]
    out += [export_stage(profile, ds) for ds in grid.used_datasets()]
    for g in grid.groups:
        out += run_stages(grid, profile, g)
    return out


def run_stages(grid: Grid, profile: dict, g: Group) -> list[Stage]:
    """The stages that train or evaluate group `g`: one into results/<profile>/runs/<name>/,
    or one per dataset replicate r into runs/<name>/d<r>/ when its budget has several. In a
    resumable profile, a budget's `seeds_per_stage` splits each into seed chunks
    (runs/<name>[/d<r>]/seeds-a-b/) and its `steps_per_stage` each chunk into stages that
    train on from where the one before stopped."""
    b = budget(profile, g.budget)
    replicates: list[int | None] = (
        [None] if g.kind != "offline" or b.datasets == 1 else list(range(b.datasets)))
    ends = b.stage_ends() if g.kind != "reference" else [None]
    out = []
    for r in replicates:
        chunks: list[list[int] | None] = [None]
        if b.seeds_per_stage is not None and g.kind != "reference":
            chunks = list(seed_chunks(b.replicate_seeds(r), b.seeds_per_stage))
        for chunk in chunks:
            before: Stage | None = None
            for end in ends:
                stop = None if end is None or end == b.steps else end
                one = run_stage(grid, profile, g, r, chunk, stop_at=stop, after=before)
                out.append(one)
                before = one
    return out


def chunk_name(seeds: Sequence[int]) -> str:
    """Folder (below a run folder) of one seed chunk: seeds-0-4, or seeds-1_3_8 when the
    seeds are not consecutive (never d<r>, the dataset-replicate folders)."""
    seeds = list(seeds)
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"seeds-{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"seeds-{seeds[0]}"
    return "seeds-" + "_".join(str(s) for s in seeds)


def seed_chunks(seeds: Sequence[int], size: int) -> list[list[int]]:
    """`seeds` cut, in order, into chunks of at most `size`."""
    if size < 1:
        raise GridError("a seed chunk holds at least one seed")
    seeds = list(seeds)
    return [seeds[i:i + size] for i in range(0, len(seeds), size)]


def _seed_text(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if len(seeds) > 1 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


def run_stage(grid: Grid, profile: dict, g: Group, replicate: int | None = None,
              chunk: Sequence[int] | None = None, stop_at: int | None = None,
              after: Stage | None = None) -> Stage:
    """The stage that trains or evaluates group `g` (on one dataset replicate, if given)
    into results/<profile>/runs/<name>/[d<r>/], or, given a `chunk` of its seeds, those seeds
    into <that folder>/<chunk_name>/ (an online learner writes <chunk folder>/<learner>/, as
    `baselines` writes <out>/<learner>/), with as many SB3 worker processes as the chunk has
    seeds. With `stop_at` it trains only to that step (`--stop-at`), and `after` is the stage
    of the same run that trains to the step before. The launcher (pipeline/launch.py) writes
    and runs chunk stages of its own; a resumable profile's budgets declare theirs.

    Outside a resumable profile a run stage starts from an empty folder unless an
    interrupted run of this checkout left its `.started` stamp; in a resumable profile it
    never clears: the learner skips a finished run with the same settings, resumes a
    partial one from its checkpoint, and refuses one with other settings."""
    p = profile["name"]
    b = budget(profile, g.budget)
    resumable = bool(profile.get("resumable", False))
    wanted = b.replicate_seeds(replicate)
    seeds = tuple(wanted if chunk is None else chunk)
    if chunk is not None and (not chunk or any(s not in wanted for s in chunk)):
        raise GridError(f"group {g.name}: seed chunk {list(chunk)} is not part of its "
                        f"seeds {_seed_text(wanted)}")
    if list(seeds) != b.seed_list:
        b = Budget(b.name, _seed_text(seeds), b.steps, b.eval_every, b.datasets)
    run_dir = f"results/{p}/{g.run_dir}"
    key = g.name
    if replicate is not None:
        run_dir, key = f"{run_dir}/d{replicate}", f"{g.name}-d{replicate}"
    sub = "" if chunk is None else f"/{chunk_name(chunk)}"
    run_dir += sub
    runs = f"results/{p}/{g.baselines_out}" if chunk is None else run_dir
    options = task_arguments(grid.tasks[g.task])
    episodes = profile["eval_episodes"]
    learner = grid.learners[g.learner]
    stop = "" if stop_at is None else f" --stop-at {stop_at}"
    if stop_at is not None and (g.kind == "reference" or b.steps is None
                                or not 0 < stop_at < b.steps):
        raise GridError(f"group {g.name}: cannot stop at step {stop_at}")
    if g.kind in ("offline", "online") and (b.steps is None or b.eval_every is None):
        raise GridError(f"profile {p!r} budget {b.name!r} needs steps and eval_every "
                        f"(group {g.name})")
    if g.kind == "offline":
        variant = learner["variants"][grid.labellers[g.labeller]["kind"]]
        data = labelled_file(grid, profile, g.dataset, g.labeller,  # type: ignore[arg-type]
                             replicate or 0)
        cmd = (f"$(PY) -m {learner['module']} train --dataset {data} --variant {variant} "
               f"--seeds {b.seeds} --steps {b.steps} --eval-every {b.eval_every} "
               f"--eval-episodes {episodes} --no-progress{stop} --out {run_dir}")
        prereqs: tuple[str, ...] = (data, _sources(learner["module"], "env"))
    elif g.kind == "online":
        workers = "" if chunk is None else f" --workers {len(chunk)}"
        cmd = (f"$(PY) -m baselines train {g.learner} --seeds {b.seeds} --steps {b.steps} "
               f"--eval-every {b.eval_every} --eval-episodes {episodes} "
               f"{options}{workers}{stop} --out {runs}")
        prereqs = (_sources("baselines", "env"),)
    else:
        cmd = (f"$(PY) -m baselines reference {g.learner} --seeds {b.seeds} "
               f"--eval-episodes {episodes} {options} --out {runs}")
        prereqs = (_sources("baselines", "env"),)
    s = stamp(p, key) + sub + ("" if stop_at is None else f"-to{stop_at}")
    if after is not None:
        prereqs = (*prereqs, after.targets[0])
    if resumable:
        recipe: tuple[str, ...] = (f"mkdir -p $(dir {s})", cmd, "touch $@")
    else:
        # A run that never started (or whose stage is out of date) starts from an empty
        # folder; one interrupted in this checkout (.started present) resumes from its
        # checkpoint.
        fresh = f"rm -rf {run_dir}"
        if replicate is not None and chunk is None:  # also a single-dataset run's leftovers
            fresh += (f"; mkdir -p results/{p}/{g.run_dir}; find results/{p}/{g.run_dir} "
                      "-mindepth 1 -maxdepth 1 ! -name 'd[0-9]*' -exec rm -rf {} +")
        recipe = (f"if [ ! -f {s}.started ]; then {fresh}; mkdir -p $(dir {s}); "
                  f"touch {s}.started; fi", cmd, f"rm -f {s}.started", "touch $@")
    start = 0 if after is None else (after.stop_at or 0)
    trained = None if b.steps is None else (stop_at or b.steps) - start
    tail = "" if stop_at is None else f"-to{stop_at}"
    targets = (f"{s}.done",)
    once = False
    if resumable and g.kind == "reference":
        # deterministic evaluations, committed with the runs: made once, like the inputs
        targets = tuple(f"{runs}/{g.learner}/seed{seed}.jsonl" for seed in seeds)
        recipe, once = (cmd,), True
    return Stage(key=f"run-{key}{sub.replace('/', '-')}{tail}", targets=targets,
                 prerequisites=prereqs, recipe=recipe, command=cmd, group=g.name,
                 replicate=replicate, seeds=seeds, chunk=chunk is not None, stop_at=stop_at,
                 steps=trained, run_dir=run_dir, once=once)


def command_file(profile: str, key: str, folder: str | None = None) -> str:
    """The command file of one stage: build/grid/<profile>/<key>.cmd, or in `folder`."""
    return f"{folder or f'build/grid/{profile}'}/{key}.cmd"


def write_if_changed(path: Path, text: str) -> None:
    """Write `text` unless the file already holds it (keeps its mtime for make)."""
    if path.is_file() and path.read_text() == text:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def run_costs(grid: Grid, profile: dict, timing: dict | None = None) -> dict[str, float]:
    """Expected cost of each run stage (by stage key), for ordering them longest first.
    With a measured time for every run stage at its budget's steps (`timing`: a timing.json
    of this profile) it is seconds: offline seeds train vectorised in one process (its wall
    time), online and reference seeds one after another (their sum). Otherwise it is
    seed-steps (a reference run costs 0)."""
    grid = grid.for_profile(profile)
    walls = (timing or {}).get("wall_s_per_seed", {})
    timed_steps = (timing or {}).get("steps", {})
    measured: dict[str, float] = {}
    estimated: dict[str, float] = {}
    for g in grid.groups:
        b = budget(profile, g.budget)
        # times measured at another budget's steps say nothing about this one
        times = walls.get(g.name, {}) if b.steps in (None, timed_steps.get(g.name)) else {}
        for s in run_stages(grid, profile, g):
            estimated[s.key] = float(len(s.seeds) * (s.steps or 0))
            prefix = "" if s.replicate is None else f"d{s.replicate}/"
            wanted = [f"{prefix}{seed}" for seed in s.seeds]
            if all(k in times for k in wanted):
                values = [float(times[k]) for k in wanted]
                share = (s.steps or 0) / b.steps if b.steps else 1.0  # a stage's part of a run
                measured[s.key] = share * (max(values) if g.kind == "offline" else sum(values))
    return measured if measured.keys() == estimated.keys() else estimated


def makefile(grid: Grid, profile: dict, timing: dict | None = None,
             folder: str | None = None) -> str:
    """The make rules of one profile (included by the Makefile). GRID_RUN_STAMPS lists the
    run stages longest first (run_costs) and GRID_RUN_INPUTS the files they train on, so
    that `make reproduce` can make every input first and then start the longest runs
    first: make starts ready stages in the order it reaches them, and a run whose label was
    still being made when make first passed it waits until make has passed every other
    stage."""
    p = profile["name"]
    all_stages = stages(grid, profile)
    runs = [s for s in all_stages if s.key.startswith("run-")]
    costs = run_costs(grid, profile, timing)
    runs.sort(key=lambda s: -costs[s.key])  # stable: ties keep the grid's order
    made = {t: s for s in all_stages if not s.key.startswith("run-") for t in s.targets}
    inputs = list(dict.fromkeys(f for s in runs for f in s.prerequisites if f in made))
    # replay datasets train an online learner (minutes each): started before the rest
    inputs.sort(key=lambda f: REPLAY_COMMAND not in made[f].command)
    exports = [t for s in all_stages if s.key.startswith("minari-") for t in s.targets]
    lines = [f"# Generated by pipeline/grid.py from experiments.toml and profiles.toml "
             f"(profile {p}). Do not edit.", ""]
    lines.append(f"GRID_RUN_STAMPS := {' '.join(s.targets[0] for s in runs)}")
    lines.append(f"GRID_RUN_INPUTS := {' '.join(inputs)}")
    lines.append(f"GRID_SUMMARY_CMD := {command_file(p, 'summary', folder)}")
    lines.append(f"GRID_EXPORTS := {' '.join(exports)}")
    lines.append("")
    for s in all_stages:
        lines += rule(p, s, folder)
    return "\n".join(lines)


def rule(profile: str, s: Stage, folder: str | None = None) -> list[str]:
    """The make rule of one stage (it depends on its command file; a stage made `once`
    depends on nothing but its files' existence, so committed inputs are never remade)."""
    sep = "&:" if len(s.targets) > 1 else ":"
    prereqs = " ".join((*s.prerequisites, command_file(profile, s.key, folder)))
    head = (f"{' '.join(s.targets)} {sep} | {prereqs} setup" if s.once
            else f"{' '.join(s.targets)} {sep} {prereqs} | setup")
    return [head, *(f"\t{line}" for line in s.recipe), ""]


def summary_command(grid: Grid) -> str:
    """What the summary of a profile depends on besides the runs: its groups and labels."""
    return "\n".join(f"{g.name}\t{g.label}\t{g.run_dir}" for g in grid.groups) + "\n"


def write_makefile(profile_name: str, out: Path, grid_path: Path = EXPERIMENTS_FILE,
                   profiles_path: Path = PROFILES_FILE) -> None:
    """build/grid/<profile>.mk and the command files of its stages."""
    grid = load_grid(grid_path)
    try:
        profile = load_profile(profile_name, profiles_path)
    except KeyError as error:
        raise GridError(error.args[0]) from None
    for key in ("data_seed", "experts", "unlabeled", "eval_episodes"):
        if key not in profile:
            raise GridError(f"profile {profile_name!r} lacks {key!r}")
    timing_file = results_dir(profile_name) / "timing.json"
    timing = None
    if timing_file.is_file():
        try:
            timing = json.loads(timing_file.read_text())
        except ValueError as error:
            raise GridError(f"{timing_file}: not valid JSON ({error})") from None
    # the command files go beside the rules: OUT without its suffix (build/grid/<profile>/
    # for the default build/grid/<profile>.mk), named relative to the checkout when inside it
    folder_path = Path(out).resolve().with_suffix("")
    try:
        folder = str(folder_path.relative_to(ROOT))
    except ValueError:
        folder = str(folder_path)
    text = makefile(grid, profile, timing, folder)
    keys = {s.key for s in stages(grid, profile)} | {"summary"}
    for s in stages(grid, profile):
        write_if_changed(ROOT / command_file(profile_name, s.key, folder), s.command + "\n")
    write_if_changed(ROOT / command_file(profile_name, "summary", folder),
                     summary_command(grid.for_profile(profile)))
    remove_stale_commands(folder_path, keys)
    write_if_changed(out, text)


def remove_stale_commands(folder: Path, keys: set[str]) -> None:
    """Delete the command files in `folder` of stages the profile no longer has, except
    seed-chunk ones (`-seeds-` in the key), which the launcher writes beside them."""
    for path in folder.glob("*.cmd"):
        if path.stem not in keys and "-seeds-" not in path.stem:
            path.unlink()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.grid")
    sub = parser.add_subparsers(dest="command", required=True)
    mk = sub.add_parser("makefile", help="write the make rules of a profile")
    mk.add_argument("--profile", required=True)
    mk.add_argument("--out", type=Path, required=True)
    gr = sub.add_parser("groups", help="list the groups of the grid")
    gr.add_argument("--profile", required=True)
    args = parser.parse_args(argv)
    try:
        if args.command == "makefile":
            write_makefile(args.profile, args.out)
        else:
            profile = load_profile(args.profile)
            grid = load_grid().for_profile(profile)
            for g in grid.groups:
                b = budget(profile, g.budget)
                print(f"{g.name:12s} {g.learner:8s} {g.dataset or g.task:18s} "
                      f"{g.labeller or '-':8s} seeds {b.seeds} steps {b.steps or '-'}")
    except (GridError, KeyError, OSError) as error:
        message = error.args[0] if isinstance(error, KeyError) else str(error)
        print(f"error: {message}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
