"""The task a data set was collected on, read from its JSON sidecar, so that a learner is
evaluated on the task its data came from."""

from __future__ import annotations

import json
import os
from pathlib import Path

from env.task import TaskConfig
from env.task_io import task_from_dict, task_to_dict
from infra.fileset import sidecar_of

__all__ = ["dataset_task", "resolve_task", "task_from_dict", "task_to_dict"]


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
