"""Atomic file writes: write a temporary file next to the target, then rename it."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from infra.cli import InputError


def temporary_beside(target: str | Path) -> Path:
    """Create an empty hidden temporary file in `target`'s folder (usual permissions)."""
    target = Path(target)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600 files; give the usual permissions
    return Path(tmp)


@contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """Re-raise an OSError of the block that names no file (a full disk: `[Errno 28] No
    space left on device`) as one that names `path`."""
    try:
        yield
    except OSError as error:
        if error.filename is not None or error.errno is None:
            raise
        raise OSError(error.errno, f"{error.strerror or error} (writing {path})") from None


@contextmanager
def atomic_open(path: str | Path, mode: str = "wb") -> Iterator[IO[Any]]:
    """Open a temporary file that replaces `path` only if the block finishes without error."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with writing(path):
        tmp = temporary_beside(path)
    try:
        with writing(path), open(tmp, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def save_text(path: str | Path, text: str) -> None:
    """Write `text` atomically."""
    with atomic_open(path, "w") as handle:
        handle.write(text)


def json_text(data: Any) -> str:
    """`data` as save_json writes it: sorted keys, indented, a final newline."""
    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def save_json(path: str | Path, data: Any) -> None:
    """Write JSON (sorted keys, indented) atomically."""
    save_text(path, json_text(data))


def check_texts(files: Mapping[Path, str], command: str) -> None:
    """The output check of a command with --check: InputError naming the files of `files`
    (path -> the text the command would write) that are missing or hold another text
    ("<folder> is out of date: <names> (run <command>)"); nothing otherwise."""
    stale = [path for path, text in files.items()
             if not path.is_file() or path.read_text() != text]
    if stale:
        folder = os.path.commonpath([path.parent for path in stale])
        raise InputError(f"{folder} is out of date: {', '.join(p.name for p in stale)} "
                         f"(run {command})")


def check_writable(path: str | Path, what: str = "output") -> None:
    """Raise OSError (one line, naming `path`) unless a file could be placed at `path`.

    `path` must not be a folder, and its nearest existing ancestor must be a folder in
    which a file can be created (probed with a temporary that is removed at once), so
    that a command can refuse an unwritable output before it does any work.
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{what} {path} is a folder, expected a file")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise NotADirectoryError(f"{what} {path}: {folder} is not a folder")
    try:
        temporary_beside(folder / path.name).unlink()
    except OSError as error:
        raise OSError(f"{what} {path} cannot be written ({error.strerror or error})") from None
