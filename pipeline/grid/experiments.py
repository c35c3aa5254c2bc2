"""The experiment grid of experiments.toml, checked: tasks, datasets, labellers, learners
and groups, and the named budgets of a profile (profiles.toml) that the groups run with.
`load_grid()` and `budget(profile, name)` are the only ways to read them; every other
module (stage resolution, summary, tables, claims) works from what they return.

Standard library only: the Makefile runs pipeline.run.makefile with the system Python.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from infra.paths import ROOT
from infra.seeds import MAX_SEED, parse_seed_list
from pipeline.grid.kinds import LearnerKind, learner_kind
from pipeline.grid.profiles import load_profile, nearest
from pipeline.grid.rows import (  # noqa: F401 - re-exported: the grid's vocabulary
    MIXTURE_NAMES,
    OTR_LABEL_OPTIONS,
    REWARD_SOURCES,
    TASK_OPTIONS,
    Dataset,
    GridError,
    Labeller,
    Learner,
    Method,
    Task,
    check_closed,
    check_name,
    parse_dataset,
    parse_labeller,
    parse_learner,
    parse_method,
    parse_task,
    profile_list,
    require,
)

EXPERIMENTS_FILE = ROOT / "experiments.toml"
# The groups that figures, tables and the report single out, each named once in [roles].
ROLES = {"headline": "the paper's setting: OTR with 10 demonstrations and IQL, the headline "
                     "dataset",
         "one_demo": "the same with one demonstration (the demonstration-count comparison)"}
MAX_REPLICATES = 50  # replicate r of a dataset is collected with data_seed + seed_offset + r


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
    rewards: str | None = None  # offline groups: the reward source its labeller gives
    hyperparameters: tuple[tuple[str, object], ...] = ()  # the learner's, set for this group
    method: str | None = None  # a regime group: the [methods.<name>] it runs
    regime: str | None = None  # and the [[regimes]] row it runs on
    paper: str | None = None  # the paper's number for this setting, as printed there
    paper_value: float | None = None  # that number, where it is on this task's reward scale

    @property
    def learner_kind(self) -> LearnerKind:
        """What its learner's kind means (pipeline.grid.kinds)."""
        return learner_kind(self.kind)

    @property
    def run_dir(self) -> str:
        """Folder of the group's runs, relative to results/<profile>/. A nested learner
        (`baselines`) writes <out>/<learner>/, so such a group not named after its learner
        gets --out runs/<name> and its runs land in runs/<name>/<learner>/."""
        if self.learner_kind.nested_out and self.name != self.learner:
            return f"runs/{self.name}/{self.learner}"
        return f"runs/{self.name}"

    @property
    def baselines_out(self) -> str:
        """The --out folder of a nested learner's group, relative to results/<profile>/."""
        return "runs" if self.name == self.learner else f"runs/{self.name}"


@dataclass(frozen=True)
class Variant:
    """A [[variants]] row: groups of the grid again on another task."""

    name: str
    label: str
    task: str
    groups: dict[str, str]  # each group it runs again -> its group on the variant's task


@dataclass(frozen=True)
class Grid:
    """The validated contents of experiments.toml."""

    tasks: dict[str, Task]
    datasets: dict[str, Dataset]
    labellers: dict[str, Labeller]
    learners: dict[str, Learner]
    groups: tuple[Group, ...]
    diagnostics: tuple[tuple[str, str], ...] = ()  # (dataset, labeller) labelled only
    methods: dict[str, Method] = dataclasses.field(default_factory=dict)  # regime methods
    regimes: tuple[str, ...] = ()  # the [[regimes]] names, in order
    roles: dict[str, str] = dataclasses.field(default_factory=dict)  # role -> group name
    variants: dict[str, Variant] = dataclasses.field(default_factory=dict)

    def role(self, name: str) -> Group:
        """The group that plays role `name` (ROLES); KeyError for an undeclared role."""
        if name not in self.roles:
            raise KeyError(f"experiments.toml declares no role {name!r} in [roles]")
        return self.group(self.roles[name])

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

    def score_anchors(self) -> tuple[str | None, str | None]:
        """The reference learners whose groups are a task's score 0 and 100 (`score_anchor`
        of experiments.toml's learners; None where none is declared)."""
        by = {lr.score_anchor: lr.name for lr in self.learners.values()}
        return by.get("floor"), by.get("ceiling")

    def group(self, name: str) -> Group:
        for g in self.groups:
            if g.name == name:
                return g
        raise KeyError(f"no group {name!r} in the experiment grid")

    def labelled_datasets(self) -> list[tuple[str, str]]:
        """(dataset, labeller) pairs of the offline groups (in group order), then those labelled
        for diagnostics only, without repeats."""
        pairs: list[tuple[str, str]] = []
        wanted = [(g.dataset, g.labeller) for g in self.groups if g.learner_kind.reads_data]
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
            if g.learner_kind.reads_data:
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


def _hyperparameters(value: object, where: str) -> tuple[tuple[str, object], ...]:
    """A `hyperparameters` table as (name, value) pairs: names of the learner's dataclass
    fields (checked against its bounds by pipeline.grid.hyperparameters), values numbers, strings,
    booleans or lists of integers."""
    if value is None:
        return ()
    if not isinstance(value, dict):
        raise GridError(f"{where}: hyperparameters must be a table of name = value")
    for name, v in value.items():
        if not name.isidentifier():
            raise GridError(f"{where}: hyper-parameter name {name!r} is not a field name")
        scalar = isinstance(v, bool | int | str) or (isinstance(v, float) and math.isfinite(v))
        ints = isinstance(v, list) and v and all(isinstance(x, int) and not isinstance(x, bool)
                                                 for x in v)
        if not (scalar or ints):
            raise GridError(f"{where}: hyper-parameter {name} must be a finite number, a "
                            "string, a boolean or a list of integers")
    return tuple(value.items())


def hyperparameter_arguments(pairs: tuple[tuple[str, object], ...]) -> list[str]:
    """The learner options that set `pairs` (`--name value`; a boolean as --name/--no-name,
    a list as a,b,c), as `add_dataclass_options` derives them from the field names."""
    out: list[str] = []
    for name, value in pairs:
        option = "--" + name.replace("_", "-")
        if isinstance(value, bool):
            out.append(option if value else "--no-" + option[2:])
        elif isinstance(value, list):
            out += [option, ",".join(str(v) for v in value)]
        else:
            out += [option, str(value)]
    return out


def _named_rows(rows: object, section: str) -> list[tuple[str, dict]]:
    """The rows of an array of tables ([[regimes]], [[variants]]), each with its name, its
    keys and name checked."""
    if not isinstance(rows, list):
        raise GridError(f"experiments.toml: {section} must be [[{section}]] rows")
    out = []
    for i, row in enumerate(rows):
        check_closed(row, section, f"experiments.toml {section}[{i}]")
        name = str(require(row, "name", f"{section}[{i}]"))
        check_name(name, f"{section}[{i}]")
        out.append((name, row))
    return out


def expand_regimes(methods: Mapping[str, Method], rows: object) -> list[dict]:
    """The group rows of the regime x method cross product: for each [[regimes]] row (in
    order) each method it names (default: every [methods.<name>], in order), as group
    `<method>_<regime>` labelled "<method label>, <regime label>", run by the profiles both
    the regime and the method allow."""
    out = []
    for name, regime in _named_rows(rows, "regimes"):
        where = f"regime {name}"
        chosen = regime.get("methods", list(methods))
        if not (isinstance(chosen, list) and chosen):
            raise GridError(f"{where}: methods must be a non-empty list of method names")
        for m in chosen:
            if m not in methods:
                raise GridError(f"{where}: unknown method {m!r}{nearest(str(m), methods)}")
            method = methods[m]
            row = {"name": f"{m}_{name}",
                   "label": f"{method.label}, {regime.get('label', name)}",
                   "learner": method.learner, "labeller": method.labeller,
                   "dataset": require(regime, "dataset", where),
                   "budget": require(regime, "budget", where),
                   "_method": m, "_regime": name}
            allowed = [p for p in (regime.get("profiles"), method.profiles) if p is not None]
            if allowed:
                row["profiles"] = [p for p in allowed[0] if all(p in a for a in allowed)]
                if not row["profiles"]:
                    continue  # no profile runs this method on this regime
            if method.hyperparameters is not None:
                row["hyperparameters"] = method.hyperparameters
            out.append(row)
    return out


def _string_map(value: object, where: str) -> dict[str, str]:
    if not (isinstance(value, dict) and all(isinstance(v, str) for v in value.values())):
        raise GridError(f"{where}: must map names to names")
    return dict(value)


def expand_variants(rows: object, explicit: list[dict]) -> list[tuple[Variant, list[dict]]]:
    """The group rows of each [[variants]] row, with the variant's task: each group its
    `groups` table names (explicit groups, in the table's order) again, as group
    `<group>_<variant>` labelled "<label>, <variant label>", on the variant's task, with its
    dataset and labeller replaced through `datasets` and `labellers` (a labeller missing
    there is kept) and its budget through `budgets` (likewise); the learner, hyper-parameters
    and profiles are the group's. A group's entry may set its own label (before the suffix),
    budget, profiles, hyper-parameters and the paper's number (`paper`, `paper_value`, never
    taken from the group: the paper prints them per setting)."""
    by_name = {row.get("name"): row for row in explicit if isinstance(row, dict)}
    out = []
    for name, variant in _named_rows(rows, "variants"):
        where = f"variant {name}"
        task = str(require(variant, "task", where))
        datasets = _string_map(variant.get("datasets", {}), f"{where}: datasets")
        labellers = _string_map(variant.get("labellers", {}), f"{where}: labellers")
        budgets = _string_map(variant.get("budgets", {}), f"{where}: budgets")
        groups = require(variant, "groups", where)
        if not (isinstance(groups, dict) and groups):
            raise GridError(f"{where}: groups must name the groups it runs again")
        made = []
        for base_name, own in groups.items():
            check_closed(own, "variant groups", f"{where}: groups.{base_name}")
            if base_name not in by_name:
                raise GridError(f"{where}: unknown group {base_name!r}"
                                f"{nearest(str(base_name), [str(n) for n in by_name])}")
            base = by_name[base_name]
            row = {k: v for k, v in base.items() if k not in ("paper", "paper_value")}
            row |= {"name": f"{base_name}_{name}",
                    "label": f"{own.get('label', base.get('label', base_name))}, "
                             f"{variant.get('label', name)}",
                    "task": task, "budget": budgets.get(str(base.get("budget")),
                                                        base.get("budget"))}
            if "dataset" in base:
                if base["dataset"] not in datasets:
                    raise GridError(f"{where}: group {base_name} trains on "
                                    f"{base['dataset']!r}, which datasets does not replace")
                row["dataset"] = datasets[base["dataset"]]
            if "labeller" in base:
                row["labeller"] = labellers.get(base["labeller"], base["labeller"])
            row |= {k: v for k, v in own.items() if k != "label"}
            made.append(row)
        out.append((Variant(name, str(variant.get("label", name)), task,
                            {str(b): f"{b}_{name}" for b in groups}), made))
    return out


def _named_tables(data: dict, section: str) -> dict:
    table = data.get(section, {})
    if not isinstance(table, dict):
        raise GridError(f"experiments.toml: [{section}] must hold named tables")
    return table


def parse_group(row: dict, i: int, tasks: Mapping[str, Task], datasets: Mapping[str, Dataset],
                labellers: Mapping[str, Labeller], learners: Mapping[str, Learner]) -> Group:
    """One group row, checked against the rows it names."""
    where = f"groups[{i}]"
    name = str(require(row, "name", where))
    check_name(name, where)
    where = f"group {name}"
    learner_name = str(require(row, "learner", where))
    if learner_name not in learners:
        raise GridError(f"{where}: unknown learner {learner_name!r}")
    learner = learners[learner_name]
    dataset = labeller = rewards = None
    if learner.learner_kind.reads_data:
        dataset = str(require(row, "dataset", where))
        labeller = str(require(row, "labeller", where))
        if dataset not in datasets:
            raise GridError(f"{where}: unknown dataset {dataset!r}")
        if labeller not in labellers:
            raise GridError(f"{where}: unknown labeller {labeller!r}")
        rewards = labellers[labeller].labeller_kind.rewards
        if rewards not in learner.rewards:
            raise GridError(f"{where}: learner {learner_name!r} cannot use a "
                            f"{labellers[labeller].kind!r} labeller (it trains on "
                            f"{', '.join(learner.rewards)} rewards, that labeller gives "
                            f"{rewards})")
        task = datasets[dataset].task
        if "task" in row and row["task"] != task:
            raise GridError(f"{where}: task {row['task']!r} differs from its dataset's")
    else:
        task = str(require(row, "task", where))
        if task not in tasks:
            raise GridError(f"{where}: unknown task {task!r}")
    profiles = profile_list(row.get("profiles"), where)
    hyperparameters = _hyperparameters(row.get("hyperparameters"), where)
    if hyperparameters and not learner.learner_kind.trains:
        raise GridError(f"{where}: a reference policy has no hyperparameters")
    paper, paper_value = row.get("paper"), row.get("paper_value")
    if paper is not None and not isinstance(paper, str):
        raise GridError(f"{where}: paper must be the paper's number as text")
    if paper_value is not None and (paper is None or isinstance(paper_value, bool)
                                    or not isinstance(paper_value, int | float)
                                    or not 0 <= paper_value <= 1):
        raise GridError(f"{where}: paper_value must be a number in [0, 1] beside paper")
    return Group(name=name, label=str(row.get("label", name)), learner=learner_name,
                 kind=learner.kind, task=task, budget=str(require(row, "budget", where)),
                 dataset=dataset, labeller=labeller,
                 profiles=profiles, rewards=rewards,
                 hyperparameters=hyperparameters, method=row.get("_method"),
                 regime=row.get("_regime"), paper=paper,
                 paper_value=None if paper_value is None else float(paper_value))


def _check_distinct(names: list[str]) -> None:
    if len(set(names)) != len(names):
        raise GridError(f"group names repeat: {sorted({n for n in names if names.count(n) > 1})}")


def parse_grid(data: dict) -> Grid:
    """Check every key and every reference between the tables; GridError naming the entry
    otherwise."""
    check_closed(data, "", "experiments.toml")
    for section in ("groups", "diagnostics"):
        rows = data.get(section, [])
        if not isinstance(rows, list):
            raise GridError(f"experiments.toml: {section} must be [[{section}]] rows")
        for i, row in enumerate(rows):
            label = row.get("name", i) if isinstance(row, dict) else i
            check_closed(row, section, f"experiments.toml {section}[{label}]")
    tasks = {n: parse_task(n, r) for n, r in _named_tables(data, "tasks").items()}
    learners = {n: parse_learner(n, r) for n, r in _named_tables(data, "learners").items()}
    anchors = [lr.score_anchor for lr in learners.values() if lr.score_anchor is not None]
    if len(set(anchors)) != len(anchors):
        raise GridError("learners: each score_anchor may be declared by one learner only")
    datasets = {n: parse_dataset(n, r, tasks, learners)
                for n, r in _named_tables(data, "datasets").items()}
    offsets = [ds.seed_offset for ds in datasets.values()]
    if len(set(offsets)) != len(offsets):  # replicates are checked per profile (stages)
        raise GridError("datasets must have distinct seed_offset values (disjoint episode seeds)")
    labellers = {n: parse_labeller(n, r) for n, r in _named_tables(data, "labellers").items()}
    methods = {n: parse_method(n, r) for n, r in _named_tables(data, "methods").items()}
    explicit = list(data.get("groups", []))
    expanded = expand_regimes(methods, data.get("regimes", []))
    # the regime groups follow the last explicit group trained on one of their datasets
    # (table order: the groups sharing data stay together), or come last
    shared = {row["dataset"] for row in expanded}
    at = max((i + 1 for i, row in enumerate(explicit)
              if isinstance(row, dict) and row.get("dataset") in shared), default=len(explicit))
    groups = [parse_group(row, i, tasks, datasets, labellers, learners)
              for i, row in enumerate([*explicit[:at], *expanded, *explicit[at:]])]
    _check_distinct([g.name for g in groups])
    variants, blocks = {}, []
    for variant, rows in expand_variants(data.get("variants", []), explicit):
        task = variant.task
        if task not in tasks:
            raise GridError(f"variants: unknown task {task!r}{nearest(task, tasks)}")
        variants[variant.name] = variant
        made = [parse_group(row, i, tasks, datasets, labellers, learners)
                for i, row in enumerate(rows)]
        # a variant's groups come before the other groups on its task (else last), after
        # the groups of the variants declared before it
        first = next((i for i, g in enumerate(groups) if g.task == task), len(groups))
        blocks.append((first, len(blocks), made))
    for first, _, made in sorted(blocks, reverse=True, key=lambda b: b[:2]):
        groups[first:first] = made
    names = [g.name for g in groups]
    _check_distinct(names)
    if not groups:
        raise GridError("the grid declares no groups")
    diagnostics = []
    for i, row in enumerate(data.get("diagnostics", [])):
        where = f"diagnostics[{i}]"
        dataset, labeller = require(row, "dataset", where), require(row, "labeller", where)
        if dataset not in datasets or labeller not in labellers:
            raise GridError(f"{where}: unknown dataset or labeller ({dataset}, {labeller})")
        if not labellers[str(labeller)].labeller_kind.writes_labels:
            raise GridError(f"{where}: labeller {labeller!r} writes no labels to diagnose")
        diagnostics.append((str(dataset), str(labeller)))
    roles = data.get("roles", {})
    if not isinstance(roles, dict):
        raise GridError("experiments.toml: [roles] must map role names to group names")
    for role, group in roles.items():
        if role not in ROLES:
            raise GridError(f"roles: unknown role {role!r} (known: {', '.join(ROLES)})")
        if group not in names:
            raise GridError(f"roles: {role} names {group!r}, which is not a group")
    missing = [r for r in ROLES if r not in roles]
    if missing:
        raise GridError(f"roles: no group plays {missing[0]!r} ({ROLES[missing[0]]})")
    return Grid(tasks, datasets, labellers, learners, tuple(groups), tuple(diagnostics),
                roles=dict(roles), methods=methods, variants=variants,
                regimes=tuple(str(r["name"]) for r in data.get("regimes", [])))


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
