"""JSON-lines records: strict JSON (no NaN/Infinity tokens), appended durably, read with the
file and line named on a bad record."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from infra.atomic import writing


class RecordError(ValueError):
    """A JSON-lines file that cannot be read as records."""


def jsonable(value: object) -> object:
    """numpy arrays and scalars as plain lists and numbers (recursively)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    return value


def non_finite_fields(record: object, prefix: str = "") -> list[str]:
    """Dotted paths of every NaN or infinite float inside `record`."""
    if isinstance(record, float):
        return [] if math.isfinite(record) else [prefix or "<value>"]
    if isinstance(record, dict):
        return [p for k, v in record.items()
                for p in non_finite_fields(v, f"{prefix}.{k}" if prefix else str(k))]
    if isinstance(record, list | tuple):
        return [p for i, v in enumerate(record) for p in non_finite_fields(v, f"{prefix}[{i}]")]
    return []


def dumps(record: dict) -> str:
    """One record as strict JSON; ValueError naming the non-finite fields otherwise."""
    record = jsonable(record)  # type: ignore[assignment]
    bad = non_finite_fields(record)
    if bad:
        raise ValueError(f"record has non-finite values in {', '.join(bad[:5])}")
    return json.dumps(record, sort_keys=True, allow_nan=False)


def append_jsonl(path: str | Path, records: Sequence[dict]) -> None:
    """Append records to a JSON-lines file (flushed and fsynced); all are checked first."""
    lines = [dumps(r) + "\n" for r in records]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with writing(path), path.open("a") as handle:
        handle.writelines(lines)
        handle.flush()
        os.fsync(handle.fileno())


def _reject_constant(token: str) -> float:
    raise ValueError(f"non-finite number {token}")


def read_jsonl(path: str | Path) -> list[dict]:
    """Every record of a JSON-lines file; RecordError naming the file and line otherwise."""
    path = Path(path)
    records = []
    with path.open() as handle:
        for number, line in enumerate(handle, 1):
            if not line.strip():
                continue
            try:
                record = json.loads(line, parse_constant=_reject_constant)
            except ValueError as error:
                raise RecordError(f"{path}:{number}: not a valid JSON record ({error})") from None
            if not isinstance(record, dict):
                raise RecordError(f"{path}:{number}: a record must be a JSON object")
            records.append(record)
    return records


def read_json(path: str | Path) -> dict:
    """A JSON object from a file; RecordError naming the file otherwise."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(), parse_constant=_reject_constant)
    except FileNotFoundError:
        raise RecordError(f"{path} does not exist") from None
    except (ValueError, UnicodeDecodeError) as error:
        raise RecordError(f"{path}: not valid JSON ({error})") from None
    if not isinstance(data, dict):
        raise RecordError(f"{path}: expected a JSON object")
    return data
