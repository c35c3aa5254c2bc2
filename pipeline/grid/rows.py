"""The typed rows of experiments.toml, each parsed and checked in one function: tasks,
datasets, labellers, learners and regime methods. pipeline.grid.experiments composes them into
the grid and checks the references between them.

Standard library only: the Makefile runs pipeline.run.makefile with the system Python.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from pipeline.grid.kinds import LABELLER_KINDS, LEARNER_KINDS, LabellerKind, LearnerKind
from pipeline.grid.profiles import SAFE_NAME, ConfigError, nearest, unknown_keys
from pipeline.grid.sources import module_constant

REWARD_SOURCES = ("labels", "true", "none")  # a copy of contract.dataset's (a test checks)
# The options a [tasks.<name>] row may set and their values: env/task.py's TASK_OPTIONS, read
# from its source (this module may not import env, whose package imports gymnasium). Every
# stage that runs the environment gets a row's options as --<option> <value>.
TASK_OPTIONS: dict[str, tuple[str, ...]] = module_constant(  # type: ignore[assignment]
    "env.task", "TASK_OPTIONS")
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
# The reference policies that fix a task's normalised score (D4RL's): its 0 and its 100.
SCORE_ANCHORS = ("floor", "ceiling")
# The behaviour mixtures of env/behaviour.py (MIXTURES; a test checks they agree).
MIXTURE_NAMES = ("mixed-v1", "medium-v1", "low-v1")
# The closed sets of keys of experiments.toml's tables (a task row's options are
# TASK_OPTIONS and `description`).
GRID_KEYS = {
    "": ("tasks", "datasets", "labellers", "learners", "groups", "methods", "regimes",
         "variants", "roles", "diagnostics"),
    "datasets": ("task", "mixture", "source", "learner", "seed_offset", "description"),
    "labellers": ("kind", "demos", "options", "value", "description"),
    "learners": ("kind", "module", "rewards", "score_anchor", "description"),
    "groups": ("name", "label", "learner", "dataset", "labeller", "task", "budget",
               "profiles", "hyperparameters", "paper", "paper_value"),
    "methods": ("label", "learner", "labeller", "hyperparameters", "profiles", "description"),
    "regimes": ("name", "label", "dataset", "budget", "methods", "profiles"),
    "diagnostics": ("dataset", "labeller"),
    "variants": ("name", "label", "task", "datasets", "labellers", "budgets", "groups"),
    "variant groups": ("label", "budget", "paper", "paper_value", "profiles",
                       "hyperparameters"),
}


class GridError(ValueError):
    """An experiments.toml or profiles.toml entry that does not fit the grid."""


def require(table: Mapping, key: str, where: str) -> object:
    """table[key], or GridError naming `where` and the missing key."""
    if key not in table:
        raise GridError(f"{where}: missing key {key!r}")
    return table[key]


def check_name(name: str, where: str) -> None:
    """GridError unless `name` is a safe path component, as profile names must be (names of
    the grid become folders, make targets and command-line values)."""
    if not SAFE_NAME.fullmatch(name):
        raise GridError(f"{where}: name {name!r} may hold only ASCII letters, digits, - and _, "
                        "a letter or digit first")


def check_closed(table: object, section: str, where: str) -> None:
    """GridError naming the first unknown key of one experiments.toml table."""
    if not isinstance(table, dict):
        raise GridError(f"{where}: not a table")
    try:
        unknown_keys(table, GRID_KEYS[section], where)
    except ConfigError as error:
        raise GridError(str(error)) from None


def _opened(section: str, name: str, row: object) -> tuple[dict, str]:
    """One named row of `section`, its keys and name checked, and where it is."""
    where = f"{section}.{name}"
    check_closed(row, section, f"experiments.toml {where}")
    assert isinstance(row, dict)
    check_name(name, where)
    return row, where


def _kind(table: Mapping, where: str, kinds: Mapping[str, object]) -> str:
    kind = require(table, "kind", where)
    if kind not in kinds:
        raise GridError(f"{where}: kind must be one of {tuple(kinds)}")
    return str(kind)


@dataclass(frozen=True)
class Task:
    """A [tasks.<name>] row: options of env/task.py's TaskConfig."""

    name: str
    options: tuple[tuple[str, str], ...]  # (option, value), in TASK_OPTIONS order
    description: str = ""

    def arguments(self) -> list[str]:
        """The options as command-line arguments (`--<option> <value>`)."""
        return [word for key, value in self.options for word in (f"--{key}", value)]


def parse_task(name: str, row: object) -> Task:
    where = f"tasks.{name}"
    check_name(name, where)
    if not isinstance(row, dict):
        raise GridError(f"{where}: not a table")
    if row.get("trajectory") not in TRAJECTORIES:
        raise GridError(f"{where}: trajectory must be one of {TRAJECTORIES}")
    for key, value in row.items():
        if key == "description":
            continue
        if key not in TASK_OPTIONS:
            raise GridError(f"{where}: unknown option {key!r} (known: "
                            f"{', '.join(TASK_OPTIONS)})")
        if value not in TASK_OPTIONS[key]:
            raise GridError(f"{where}: {key} must be one of {TASK_OPTIONS[key]}")
    return Task(name, tuple((k, str(row[k])) for k in TASK_OPTIONS if k in row),
                str(row.get("description", "")))


@dataclass(frozen=True)
class Dataset:
    """A [datasets.<name>] row: collected from a behaviour mixture, or the replay buffer of
    an online learner."""

    name: str
    task: str
    seed_offset: int
    source: str = "mixture"
    mixture: str | None = None
    learner: str | None = None  # a replay dataset's online learner
    description: str = ""

    @property
    def collected(self) -> bool:
        """Whether it is collected from a behaviour mixture (not a replay)."""
        return self.source == "mixture"


def parse_dataset(name: str, row: object, tasks: Mapping[str, Task],
                  learners: Mapping[str, Learner]) -> Dataset:
    row, where = _opened("datasets", name, row)
    task = str(require(row, "task", where))
    if task not in tasks:
        raise GridError(f"{where}: unknown task {task!r}")
    source = row.get("source", "mixture")
    if source not in DATASET_SOURCES:
        raise GridError(f"{where}: source must be one of {DATASET_SOURCES}")
    mixture = online = None
    if source == "mixture":
        mixture = str(require(row, "mixture", where))
        if mixture not in MIXTURE_NAMES:
            raise GridError(f"{where}: unknown mixture {mixture!r} (known: "
                            f"{', '.join(MIXTURE_NAMES)})")
    else:
        online = str(require(row, "learner", where))
        if not (online in learners and learners[online].learner_kind.learns_online):
            raise GridError(f"{where}: a replay dataset needs an online learner, got {online!r}")
    offset = require(row, "seed_offset", where)
    if not isinstance(offset, int) or isinstance(offset, bool) or not 0 <= offset <= 900:
        raise GridError(f"{where}: seed_offset must be an integer in [0, 900]")
    return Dataset(name, task, offset, source, mixture, online,
                   str(row.get("description", "")))


@dataclass(frozen=True)
class Labeller:
    """A [labellers.<name>] row: OTR with its demonstrations and options, a constant, the
    true reward or none."""

    name: str
    kind: str
    demos: int | None = None
    options: tuple[str, ...] = ()
    value: int | float | None = None  # as written (its text goes into the command)
    description: str = ""

    @property
    def labeller_kind(self) -> LabellerKind:
        """What its kind means (pipeline.grid.kinds)."""
        return LABELLER_KINDS[self.kind]


def parse_labeller(name: str, row: object) -> Labeller:
    row, where = _opened("labellers", name, row)
    kind_name = _kind(row, where, LABELLER_KINDS)
    kind = LABELLER_KINDS[kind_name]
    demos = row.get("demos")
    if kind.uses_demos and not (isinstance(demos, int) and not isinstance(demos, bool)
                                and demos >= 1):
        raise GridError(f"{where}: an {kind_name} labeller needs demos >= 1")
    options = row.get("options", [])
    if kind.takes_options and not (isinstance(options, list) and all(
            isinstance(o, str) and o and all(c.isalnum() or c in "-_.=," for c in o)
            for o in options) and (not options or options[0].startswith("--"))):
        raise GridError(f"{where}: options must be a list of otr label options and values "
                        "(letters, digits, - _ . = ,)")
    for option in (o.split("=", 1)[0] for o in options if o.startswith("--")):
        if option not in OTR_LABEL_OPTIONS:
            raise GridError(f"{where}: unknown otr label option {option!r}"
                            f"{nearest(option, OTR_LABEL_OPTIONS)}")
    value = row.get("value")
    if kind.needs_value and (not isinstance(value, int | float) or isinstance(value, bool)
                             or not math.isfinite(value)):
        raise GridError(f"{where}: a {kind_name} labeller needs a finite numeric value")
    return Labeller(name, kind_name, demos if isinstance(demos, int) else None,
                    tuple(options), value,
                    str(row.get("description", "")))


@dataclass(frozen=True)
class Learner:
    """A [learners.<name>] row: its kind, and for an offline learner its package and the
    reward sources it trains on."""

    name: str
    kind: str
    module: str | None = None
    rewards: tuple[str, ...] = ()
    score_anchor: str | None = None  # a reference policy: the score's 0 or 100 (SCORE_ANCHORS)
    description: str = ""

    @property
    def learner_kind(self) -> LearnerKind:
        """What its kind means (pipeline.grid.kinds)."""
        return LEARNER_KINDS[self.kind]


def parse_learner(name: str, row: object) -> Learner:
    row, where = _opened("learners", name, row)
    kind = _kind(row, where, LEARNER_KINDS)
    rewards = row.get("rewards", [])
    if LEARNER_KINDS[kind].reads_data:
        require(row, "module", where)
        if not (isinstance(rewards, list) and rewards
                and all(r in REWARD_SOURCES for r in rewards)):
            raise GridError(f"{where}: an offline learner needs rewards, a list of the reward "
                            f"sources it trains on ({', '.join(REWARD_SOURCES)})")
    anchor = row.get("score_anchor")
    if anchor is not None and (anchor not in SCORE_ANCHORS or LEARNER_KINDS[kind].trains):
        raise GridError(f"{where}: score_anchor must be one of {SCORE_ANCHORS}, on a reference "
                        "policy")
    module = row.get("module")
    return Learner(name, kind, None if module is None else str(module),
                   tuple(str(r) for r in rewards) if isinstance(rewards, list) else (),
                   anchor, str(row.get("description", "")))


@dataclass(frozen=True)
class Method:
    """A [methods.<name>] row: a learner with a labeller, run on every regime that names it."""

    name: str
    label: str
    learner: str
    labeller: str
    hyperparameters: object = None  # checked with the groups it makes
    profiles: tuple[str, ...] | None = None  # the profiles that run it (None: every one)
    description: str = ""


def profile_list(value: object, where: str, error: type[Exception] = GridError
                 ) -> tuple[str, ...] | None:
    """A row's `profiles` (None: every profile); `error` naming the row unless it is a
    non-empty list of names."""
    if value is None:
        return None
    if not (isinstance(value, list) and value and all(isinstance(x, str) for x in value)):
        raise error(f"{where}: profiles must be a non-empty list of profile names")
    return tuple(value)


def parse_method(name: str, row: object) -> Method:
    row, where = _opened("methods", name, row)
    return Method(name, str(require(row, "label", where)), str(require(row, "learner", where)),
                  str(require(row, "labeller", where)), row.get("hyperparameters"),
                  profile_list(row.get("profiles"), where), str(row.get("description", "")))
