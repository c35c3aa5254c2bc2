"""The task a data set was collected on, read from its JSON sidecar, so that a learner is
evaluated on the task its data came from."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

from env.task import TaskConfig
from env.trajectories import AuthorsSquareParams, SplineParams, SquareParams
from infra.fileset import sidecar_of

_NESTED = {"square": SquareParams, "spline": SplineParams, "authors_square": AuthorsSquareParams}


def _tuples(value: Any) -> Any:
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _build(cls: type, d: dict, where: str) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"{where}: unknown task field(s) {unknown}")
    return cls(**{k: _tuples(v) for k, v in d.items()})


def task_from_dict(d: dict, where: str = "task") -> TaskConfig:
    """A TaskConfig from `dataclasses.asdict(task)` as written to JSON; ValueError otherwise."""
    if not isinstance(d, dict):
        raise ValueError(f"{where}: a task must be a JSON object")
    d = dict(d)
    for key, cls in _NESTED.items():
        if key in d:
            d[key] = _build(cls, d[key], f"{where}.{key}")
    try:  # TaskConfig checks its options (env.task.TASK_OPTIONS); absent ones take defaults
        return _build(TaskConfig, d, where)
    except (TypeError, ValueError) as error:
        message = str(error)
        raise ValueError(message if message.startswith(where) else f"{where}: {message}") from None


# Fields added after runs were stored; left out of `task_to_dict` at their defaults, so the
# settings of a run on a task that does not use them are what they were before.
LATER_FIELDS = ("authors_square", "start", "reward", "termination", "expert", "observation",
                "roll")


def task_to_dict(task: TaskConfig) -> dict:
    """The task as JSON-ready data (tuples become lists), the later fields only where they
    differ from their defaults (`task_from_dict` restores those)."""
    full = json.loads(json.dumps(dataclasses.asdict(task)))
    default = json.loads(json.dumps(dataclasses.asdict(TaskConfig())))
    keep = {"authors_square"} if task.trajectory == "authors_square" else set()
    return {k: v for k, v in full.items()
            if k not in LATER_FIELDS or k in keep or v != default[k]}


def _candidates(named: str, beside: Path) -> list[Path]:
    p = Path(named)
    return [p, beside.parent / p, beside.parent / p.name]


def dataset_task(dataset: str | os.PathLike, hops: int = 3) -> dict | None:
    """The task recorded by `env collect` in the data set's sidecar. The sidecar of a labelled
    data set (`otr label`: "dataset") or of a subset (`env subset`: "source") names its source
    instead; that one's sidecar is read (up to `hops` links). None if no sidecar records a
    task; ValueError for a corrupt one."""
    path = Path(dataset)
    for _ in range(hops + 1):
        side = sidecar_of(path)
        if not side.is_file():
            return None
        try:
            meta = json.loads(side.read_text())
        except (ValueError, UnicodeDecodeError) as error:
            raise ValueError(f"data set sidecar {side} is not valid JSON ({error})") from None
        if not isinstance(meta, dict):
            return None
        if "task" in meta:
            task_from_dict(meta["task"], f"{side}: task")  # check it now
            return meta["task"]
        source = meta.get("dataset", meta.get("source"))  # otr label, env subset
        if not isinstance(source, str):
            return None
        found = [c for c in _candidates(source, path) if c.is_file() and c != path]
        if not found:
            return None
        path = found[0]
    return None


def resolve_task(dataset: str | os.PathLike, trajectory: str | None) -> tuple[TaskConfig, str]:
    """The evaluation task of a run on `dataset` and where it came from: the data set's own
    task ("dataset"), else TaskConfig(trajectory=...) ("option") or TaskConfig() ("default").
    ValueError if an explicit trajectory contradicts the data set's."""
    recorded = dataset_task(dataset)
    if recorded is not None:
        task = task_from_dict(recorded)
        if trajectory is not None and trajectory != task.trajectory:
            raise ValueError(f"--trajectory {trajectory} contradicts the data set, which was "
                             f"collected on the {task.trajectory} task")
        return task, "dataset"
    if trajectory is not None:
        return TaskConfig(trajectory=trajectory), "option"  # type: ignore[arg-type]
    return TaskConfig(), "default"
