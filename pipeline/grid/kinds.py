"""What each kind of learner and labeller means to the pipeline, in one table.

Every question the grid, the stages, the status, the estimates and the analysis ask of a
group's learner kind (`offline`, `online`, `reference` in experiments.toml) or of a
labeller's kind (`otr`, `constant`, `env`, `none`) is answered by its object here, never by
comparing its name. Adding a kind is adding one object.

Standard library only at import (the Makefile runs pipeline.run.makefile and
pipeline.run.estimate with the system Python); a learner's hyper-parameter dataclass is
imported when it is asked for.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class RunCommand:
    """What a run stage hands its learner's command line (every value already a string)."""

    learner: str
    seeds: str
    out: str  # the --out folder (a nested learner writes <out>/<learner>/)
    cadence: tuple[str, ...]  # --steps, --eval-every, --eval-episodes[, --final-episodes]
    episodes: str
    finals: tuple[str, ...]  # --final-episodes N, or nothing
    hyperparameters: tuple[str, ...] = ()
    task_options: tuple[str, ...] = ()
    stop: tuple[str, ...] = ()  # --stop-at K, or nothing
    workers: tuple[str, ...] = ()
    module: str | None = None  # an offline learner's package (its `python -m` entry)
    data: str | None = None  # the labelled dataset an offline learner reads
    rewards: str | None = None  # the reward source it trains on


def _offline_command(c: RunCommand) -> tuple[str, list[str]]:
    return str(c.module), ["train", "--dataset", str(c.data), "--learner", c.learner,
                           "--rewards", str(c.rewards), "--seeds", c.seeds, *c.cadence,
                           *c.hyperparameters, "--no-progress", *c.stop, "--out", c.out]


def _online_command(c: RunCommand) -> tuple[str, list[str]]:
    return "baselines", ["train", c.learner, "--seeds", c.seeds, *c.cadence,
                         *c.hyperparameters, *c.task_options, *c.workers, *c.stop,
                         "--out", c.out]


def _reference_command(c: RunCommand) -> tuple[str, list[str]]:
    return "baselines", ["reference", c.learner, "--seeds", c.seeds, "--eval-episodes",
                         c.episodes, *c.finals, *c.task_options, "--out", c.out]


def _registry_config(row: Any, learner: str) -> type:
    """An offline learner's dataclass: <its module>.registry.LEARNERS[learner].config."""
    module = row.module
    try:
        registry = importlib.import_module(f"{module}.registry").LEARNERS
    except (ImportError, AttributeError):
        raise LookupError(f"{module}.registry.LEARNERS, which names its hyper-parameters, "
                          "cannot be imported") from None
    if learner not in registry:
        raise LookupError(f"not a learner of {module}.registry ({', '.join(registry)})")
    return registry[learner].config


def _baselines_config(row: Any, learner: str) -> type:
    """A stable-baselines3 learner's dataclass: baselines.config.HYPERPARAMETERS[learner]."""
    from baselines.config import HYPERPARAMETERS

    if learner not in HYPERPARAMETERS:
        raise LookupError(f"not a learner of baselines.config ({', '.join(HYPERPARAMETERS)})")
    return HYPERPARAMETERS[learner]


@dataclass(frozen=True)
class LearnerKind:
    """One kind of learner: what its groups need, how its runs are laid out and timed."""

    name: str
    reads_data: bool  # trains on a labelled dataset: a dataset, a labeller, replicates
    trains: bool  # a step budget and an evaluation cadence; checkpoints; staged and chunked
    step_unit: str  # what its steps count ("" for a policy that does not train)
    step_abbrev: str  # the same in a table cell
    vectorised_seeds: bool  # its seeds train as one program: one process, one checkpoint
    # (OUT/checkpoint.npz) and one records file; a stage takes its slowest seed's time
    nested_out: bool  # its command writes <out>/<learner>/ (stable-baselines3's layout)
    learns_online: bool  # trains by acting in the environment (so can make a replay dataset)
    accelerated: bool  # trains on a GPU where the launcher has one (a JAX program)
    command: Callable[[RunCommand], tuple[str, list[str]]]
    # the hyper-parameter dataclass of a learner (its [learners] row, its name); None for a
    # policy without hyper-parameters; LookupError naming what is missing
    config: Callable[[Any, str], type] | None = None  # (its pipeline.grid.rows.Learner, name)


OFFLINE = LearnerKind("offline", reads_data=True, trains=True, step_unit="gradient steps",
                      step_abbrev="grad.", vectorised_seeds=True, nested_out=False,
                      learns_online=False, accelerated=True, command=_offline_command,
                      config=_registry_config)
ONLINE = LearnerKind("online", reads_data=False, trains=True, step_unit="environment steps",
                     step_abbrev="env.", vectorised_seeds=False, nested_out=True,
                     learns_online=True, accelerated=False, command=_online_command,
                     config=_baselines_config)
REFERENCE = LearnerKind("reference", reads_data=False, trains=False, step_unit="",
                        step_abbrev="", vectorised_seeds=False, nested_out=True,
                        learns_online=False, accelerated=False,
                        command=_reference_command)
def processes(kind: LearnerKind, seeds: int) -> int:
    """Processes a stage of `seeds` seeds runs: one for vectorised seeds or a policy that
    does not train, else one per seed."""
    return seeds if kind.trains and not kind.vectorised_seeds else 1


def threads(kind: LearnerKind | None, seeds: int, cores: int, vectorised: int = 0) -> int:
    """CPU threads a stage of `seeds` seeds keeps busy on `cores` threads: a vectorised
    program `vectorised` of them (the machine's layout, infra.machine.vectorised_threads;
    0: all, as XLA spreads one update over every thread), an online learner one per seed
    process, anything else one."""
    if kind is None or not kind.trains:
        return 1
    if kind.vectorised_seeds:
        return min(vectorised, cores) if vectorised > 0 else cores
    return min(seeds, cores)


LEARNER_KINDS = {k.name: k for k in (OFFLINE, ONLINE, REFERENCE)}


def learner_kind(name: object) -> LearnerKind:
    """The kind named `name`; KeyError naming the known ones otherwise."""
    if name not in LEARNER_KINDS:
        raise KeyError(f"unknown learner kind {name!r} (known: {', '.join(LEARNER_KINDS)})")
    return LEARNER_KINDS[str(name)]


def group_kind(group: Mapping) -> LearnerKind:
    """The learner kind a summary records for a group (`kind`; pipeline.analysis.summary_schema
    requires it, and a hand-made group without one is read as an offline learner's)."""
    return learner_kind(group.get("kind", OFFLINE.name))


@dataclass(frozen=True)
class LabelCommand:
    """What a label stage hands its labeller's command line."""

    unlabeled: str  # the dataset to label
    out: str  # the labelled file
    experts: str | None = None  # the demonstrations (a labeller that uses them)
    options: tuple[str, ...] = ()  # the labeller row's `options`
    value: object = None  # the labeller row's `value`


def _otr_label(c: LabelCommand) -> tuple[str, list[str], tuple[str, ...]]:
    return ("otr", ["label", "--experts", str(c.experts), "--dataset", c.unlabeled, "--out",
                    c.out, *c.options], (str(c.experts), c.unlabeled))


def _constant_label(c: LabelCommand) -> tuple[str, list[str], tuple[str, ...]]:
    return ("env", ["relabel", "--data", c.unlabeled, "--constant", str(c.value), "--out",
                    c.out], (c.unlabeled,))


@dataclass(frozen=True)
class LabellerKind:
    """One kind of labeller: what reward an offline learner gets from it, and its stage."""

    name: str
    rewards: str  # the reward source (contract.dataset.REWARD_SOURCES) it gives
    uses_demos: bool  # reads expert demonstrations (`demos` of them)
    takes_options: bool = False  # `options`: options of `otr label`
    needs_value: bool = False  # `value`: the reward of every step
    under_test: bool = False  # the labeller the study tests (its groups get controls)
    control_order: int | None = None  # a control's place in the regime tables (None: none)
    control_name: str | None = None  # the control's key in the report's numbers
    imitation: bool = False  # gives no reward at all: a control for whatever learner is tested
    # its label stage's (entry, arguments, inputs); None: it writes no labels (the learner
    # reads the unlabeled file, whose true reward is stored with it)
    command: Callable[[LabelCommand], tuple[str, list[str], tuple[str, ...]]] | None = None

    @property
    def writes_labels(self) -> bool:
        """Whether a label stage writes labels-<name>.npz beside the data."""
        return self.command is not None


LABELLER_KINDS = {k.name: k for k in (
    LabellerKind("otr", rewards="labels", uses_demos=True, takes_options=True,
                 command=_otr_label, under_test=True),
    LabellerKind("constant", rewards="labels", uses_demos=False, needs_value=True,
                 command=_constant_label, control_order=0, control_name="constant"),
    LabellerKind("env", rewards="true", uses_demos=False, control_order=2, control_name="true"),
    LabellerKind("none", rewards="none", uses_demos=False, control_order=1, control_name="bc",
                 imitation=True),
)}


def labeller_kind(name: object) -> LabellerKind:
    """The labeller kind named `name`; KeyError naming the known ones otherwise."""
    if name not in LABELLER_KINDS:
        raise KeyError(f"unknown labeller kind {name!r} (known: {', '.join(LABELLER_KINDS)})")
    return LABELLER_KINDS[str(name)]
