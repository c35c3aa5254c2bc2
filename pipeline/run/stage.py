"""Run one resolved stage: `python -m pipeline.run.stage build/grid/<profile>/<key>.json`.

The stage does its own bookkeeping around its command, so that make, the recheck and the
Ray launcher run it the same way:
0. it takes the stage's lock (build/locks/<key>.lock under the checkout, an exclusive
   flock the system drops when the process ends): a second start of the same stage in the
   same checkout, from another make or the launcher, is one error and touches nothing;
1. unless its `marker` says an interrupted run of this checkout is to resume, it empties
   its `clear` folders (and the entries of `strays` other than the d<r>/ replicate folders);
2. it writes its marker, runs its command with this interpreter, and stops with the
   command's exit status if that fails (the marker stays, so the next start resumes);
3. it copies each made file to where results/ keeps it (atomically), removes its marker
   and touches its stamp.
With --if-stale it first checks freshness as make would (a target missing, or older than
an input, a source or the spec) and does nothing when the stage is fresh.

Standard library only.
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from infra.atomic import atomic_open
from infra.cli import InputError, OneLineParser, entry_point
from infra.paths import ROOT
from pipeline.grid.stage_spec import SpecError, StageSpec, read_spec

REPLICATE_DIR = re.compile(r"d[0-9]+")  # runs/<group>/d<r>/ (pipeline.analysis.aggregate)


def is_fresh(spec: StageSpec, spec_file: str | Path | None = None,
             root: Path | None = None) -> bool:
    """Whether make would leave the stage alone: every target exists and (unless the stage
    is made `once`) none is older than an input, a source or the spec file."""
    root = root or ROOT
    targets = [root / t for t in spec.targets]
    if not all(t.exists() for t in targets):
        return False
    if spec.once:
        return True
    oldest_target = min(t.stat().st_mtime for t in targets)
    needed = [root / p for p in (*spec.inputs, *spec.sources)]
    if spec_file is not None:
        needed.append(Path(spec_file))
    for path in needed:
        if not path.exists() or path.stat().st_mtime > oldest_target:
            return False
    return True


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


def clear_outputs(spec: StageSpec, root: Path) -> None:
    """Empty the stage's `clear` folders and the non-replicate entries of `strays`."""
    for folder in spec.clear:
        _remove(root / folder)
    if spec.strays is not None:
        strays = root / spec.strays
        for entry in strays.iterdir() if strays.is_dir() else ():
            if not REPLICATE_DIR.fullmatch(entry.name):
                _remove(entry)


def copy_atomically(source: Path, target: Path) -> None:
    """`source`'s bytes at `target`, written through a temporary beside it."""
    with source.open("rb") as src, atomic_open(target, "wb") as out:
        shutil.copyfileobj(src, out)


LOCKS = Path("build") / "locks"  # under the checkout: one lock file per stage key


class StageBusy(InputError):
    """The same stage is already running in this checkout."""


def take_lock(spec: StageSpec, root: Path) -> int:
    """An open descriptor holding the stage's exclusive lock; StageBusy if another process
    holds it."""
    path = root / LOCKS / f"{spec.key}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise StageBusy(f"stage {spec.key} is already running in this checkout (lock "
                        f"{path}); wait for it to end or stop it") from None
    return fd


def execute(spec: StageSpec, root: Path | None = None, python: str = sys.executable,
            stdout: object = None) -> int:
    """Run the stage with its bookkeeping (paths relative to `root`, the checkout by
    default) under its lock; the command's exit status (0 when it succeeded)."""
    root = root or ROOT
    lock = take_lock(spec, root)
    try:
        return _run(spec, root, python, stdout)
    finally:
        os.close(lock)


def _run(spec: StageSpec, root: Path, python: str, stdout: object) -> int:
    marker = None if spec.marker is None else root / spec.marker
    if marker is None or not marker.exists():
        clear_outputs(spec, root)
    if marker is not None:
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()
    for target in spec.targets:
        (root / target).parent.mkdir(parents=True, exist_ok=True)
    code = subprocess.run([python, *spec.argv], cwd=root, stdout=stdout,
                          stderr=None if stdout is None else subprocess.STDOUT).returncode
    if code != 0:
        return code
    for made, kept in spec.copies:
        copy_atomically(root / made, root / kept)
    if marker is not None:
        marker.unlink(missing_ok=True)
    if spec.stamp is not None:
        stamp = root / spec.stamp
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.touch()
    return 0


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.run.stage")
    parser.add_argument("spec", help="a stage spec written by pipeline.run.makefile")
    parser.add_argument("--if-stale", action="store_true",
                        help="do nothing when the stage is fresh (as make would judge it)")
    args = parser.parse_args(argv)
    try:
        spec = read_spec(args.spec)
    except SpecError as error:
        raise InputError(str(error)) from None
    if args.if_stale and is_fresh(spec, args.spec):
        return 0
    code = execute(spec)
    if code != 0:
        print(f"error: stage {spec.key}: {spec.entry} exited with status {code}",
              file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
