"""A task as JSON data and back: what dataset sidecars, run settings and Minari env specs hold."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from env.task import TaskConfig
from env.trajectories import SplineParams, SquareParams

_NESTED = {"square": SquareParams, "spline": SplineParams}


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
    try:
        task = _build(TaskConfig, d, where)
    except TypeError as error:
        raise ValueError(f"{where}: {error}") from None
    if task.trajectory not in ("square", "spline"):
        raise ValueError(f"{where}: unknown trajectory {task.trajectory!r}")
    return task


def task_to_dict(task: TaskConfig) -> dict:
    """The task as JSON-ready data (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(task)))
