"""A task as JSON data and back: what dataset sidecars, run settings and Minari env specs hold."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from env.task import TaskConfig
from env.trajectories import AuthorsSquareParams, SplineParams, SquareParams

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
