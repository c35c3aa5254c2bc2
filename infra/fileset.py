"""Multi-file outputs placed as one set: data files (.npz) and their JSON sidecars.

Every sidecar of a set carries the same manifest under `file_set`: the sha256 of each data
file of the set (by name, all in one folder) and an `id`, the sha256 of those entries. A
set is written in three steps: every file goes to a temporary next to its target, then the
sidecars are moved into place, then the data files. A reader (`check_member`) recomputes
the hashes of the whole set, so a process killed between two moves leaves a set that
readers refuse instead of one that mixes old and new files.

A data file without a sidecar, or with a sidecar written before manifests existed, is read
as a file of its own (nothing to check).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from infra.atomic import check_writable, temporary_beside, writing
from infra.cli import InputError, UsageError
from infra.jsonl import RecordError, read_json

SET_KEY = "file_set"
INPUTS_KEY = "inputs"  # in a derived set's sidecars: {input path: its sha256 when read}
Writer = Callable[[IO[bytes]], None]


def npz_writer(arrays: dict[str, np.ndarray]) -> Writer:
    """A function that writes `arrays` as an .npz archive to a binary handle."""

    def write(handle: IO[bytes]) -> None:
        np.savez(handle, **arrays)

    return write


def sidecar_of(path: str | Path) -> Path:
    """The JSON sidecar of a data file: X.npz -> X.json."""
    return Path(path).with_suffix(".json")


def check_output_file(out: str | Path, inputs: Sequence[str | Path], option: str = "--out",
                      suffix: str = ".npz") -> Path:
    """`out` resolved, once it is known to end in `suffix`, to overwrite no input (nor an
    input's sidecar, nor have an input as its own sidecar) and, with its sidecar, to be
    writable; UsageError (a bad argument) or OSError (one line naming the path) otherwise."""
    out = Path(out)
    if out.suffix != suffix:
        raise UsageError(f"{option} must end in {suffix}, got {out}")
    resolved = out.resolve()
    for given in inputs:
        source = Path(given).resolve()
        if resolved in (source, sidecar_of(source)) or sidecar_of(resolved) == source:
            raise UsageError(f"{option} {out} would overwrite the input {given}")
    check_writable(out, option)
    check_writable(sidecar_of(out), f"{option} sidecar")
    return resolved


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def input_hashes(paths: Sequence[str | Path]) -> dict[str, str]:
    """What a set made from `paths` records under INPUTS_KEY: each path and its sha256."""
    return {str(p): file_sha256(p) for p in paths}


def recorded_inputs(record: Mapping[str, Any]) -> dict[str, str]:
    """The inputs a sidecar records by hash: INPUTS_KEY, or a one-input command's older
    `source` and `source_sha256`."""
    inputs = record.get(INPUTS_KEY)
    if inputs is None and "source_sha256" in record:
        inputs = {record.get("source"): record["source_sha256"]}
    if inputs is None:
        return {}
    if not (isinstance(inputs, dict) and all(isinstance(k, str) and isinstance(v, str)
                                             for k, v in inputs.items())):
        raise InputError(f"malformed {INPUTS_KEY!r}: a table of path = sha256 expected")
    return inputs


def check_inputs(path: Path, record: Mapping[str, Any]) -> None:
    """InputError naming `path` if an input its sidecar recorded, where it still is, is not
    the file it was made from (re-collected or replaced since)."""
    try:
        inputs = recorded_inputs(record)
    except InputError as error:
        raise InputError(f"{sidecar_of(path)}: {error}") from None
    for source, digest in inputs.items():
        if Path(source).is_file() and file_sha256(source) != digest:
            raise InputError(f"{path} was made from {source}, which has changed since (sha256 "
                             f"{digest[:12]}... recorded, {file_sha256(source)[:12]}... now); "
                             f"restore {source} or remake {path.name}")


def set_id(files: Mapping[str, str]) -> str:
    """The identity of a set: sha256 of its sorted `name sha256` lines."""
    text = "".join(f"{name} {files[name]}\n" for name in sorted(files))
    return hashlib.sha256(text.encode()).hexdigest()


def _write_temp(target: Path, mode: str, fill: Callable[[IO[Any]], None]) -> Path:
    with writing(target):
        tmp = temporary_beside(target)
    try:
        with writing(target), open(tmp, mode) as handle:
            fill(handle)
            handle.flush()
            os.fsync(handle.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def _fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_set(members: Mapping[str | Path, tuple[Writer, Mapping[str, Any]]]) -> dict[str, Any]:
    """Write data files and their sidecars as one set; returns the manifest.

    `members` maps each data file's path to (a function writing its bytes to a binary
    handle, its sidecar's fields). All paths must share one folder, which is created if
    needed. Nothing is moved into place until every file is written; on an error before
    that, the previous files stay as they were.
    """
    paths = [Path(p) for p in members]
    folders = {p.parent for p in paths}
    if len(folders) != 1:
        raise ValueError(f"the files of a set must share one folder, got {sorted(folders)}")
    if len({sidecar_of(p) for p in paths}) != len(paths) or any(p.suffix == ".json"
                                                                 for p in paths):
        raise ValueError("data files of a set need distinct stems and must not end in .json")
    folder = folders.pop()
    folder.mkdir(parents=True, exist_ok=True)
    temps: dict[Path, Path] = {}
    try:
        hashes = {}
        for path, (write, _) in zip(paths, members.values(), strict=True):
            temps[path] = _write_temp(path, "wb", write)
            hashes[path.name] = file_sha256(temps[path])
        manifest = {"id": set_id(hashes), "files": hashes}
        for path, (_, fields) in zip(paths, members.values(), strict=True):
            record = {**fields, SET_KEY: manifest}

            def dump(handle: IO[str], record: dict = record) -> None:
                json.dump(record, handle, indent=2, sort_keys=True, allow_nan=False)
                handle.write("\n")

            temps[sidecar_of(path)] = _write_temp(sidecar_of(path), "w", dump)
        # Sidecars first: a data file written by this function never stands without the
        # sidecar that names its hash.
        order = [sidecar_of(p) for p in paths] + paths
        for target in order:
            os.replace(temps[target], target)
            del temps[target]
        _fsync_dir(folder)
    finally:
        for tmp in temps.values():
            tmp.unlink(missing_ok=True)
    return manifest


def _inconsistent(path: Path, why: str) -> InputError:
    return InputError(f"{path}: inconsistent file set ({why}); regenerate the set")


def _record(sidecar: Path) -> dict[str, Any]:
    try:
        data = read_json(sidecar)
    except RecordError as error:
        raise InputError(str(error)) from None
    if not isinstance(data, dict):
        raise InputError(f"{sidecar}: not a sidecar (a JSON table expected)")
    return data


def _manifest(sidecar: Path, data: dict[str, Any] | None = None) -> dict[str, Any] | None:
    data = _record(sidecar) if data is None else data
    manifest = data.get(SET_KEY)
    if manifest is None:
        return None
    files = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(files, dict) or manifest.get("id") != set_id(files):
        raise InputError(f"{sidecar}: malformed {SET_KEY!r} manifest")
    return manifest


def check_member(path: str | Path) -> dict[str, Any] | None:
    """Check that the data file `path` and the rest of its set belong together, and that
    the inputs it was made from (as its sidecar records them by hash) are unchanged.

    Returns the manifest, or None for a file without a manifest. InputError naming the
    file otherwise: a data file whose bytes differ from its set's record, a missing
    member, a sidecar of another set, or an input that has changed since.
    """
    path = Path(path)
    sidecar = sidecar_of(path)
    if not sidecar.is_file():
        return None
    record = _record(sidecar)
    manifest = _manifest(sidecar, record)
    if manifest is None:
        return None
    check_inputs(path, record)
    files: dict[str, str] = manifest["files"]
    if path.name not in files:
        raise _inconsistent(path, f"{sidecar.name} describes other files")
    for name, digest in sorted(files.items(), key=lambda item: item[0] != path.name):
        member = path.parent / name
        if not member.is_file():
            raise _inconsistent(path, f"{name} is missing")
        if file_sha256(member) != digest:
            raise _inconsistent(path, f"{name} is not the file its set recorded")
        other = sidecar_of(member)
        if other != sidecar:
            if not other.is_file():
                raise _inconsistent(path, f"{other.name} is missing")
            theirs = _manifest(other)
            if theirs is None or theirs["id"] != manifest["id"]:
                raise _inconsistent(path, f"{other.name} belongs to another set")
    return manifest
