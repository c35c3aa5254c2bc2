"""A stage of the pipeline resolved once, as data: what it reads, what it writes, the command
it runs (an argument list, never shell), the files its freshness depends on, and the
bookkeeping it does around that command. pipeline.grid.stages resolves experiments.toml and a
profile into these; pipeline.run.makefile writes one JSON file per stage and a make rule that runs
`python -m pipeline.run.stage <file>`; the recheck and the Ray launcher read the same specs.

Standard library only: the Makefile runs pipeline.run.makefile with the system Python.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

SPEC_VERSION = 1


@dataclass(frozen=True)
class StageSpec:
    """One stage. Paths are relative to the checkout."""

    key: str  # unique within a profile; names its spec file <key>.json
    kind: str  # data | subset | label | export | run
    targets: tuple[str, ...]  # the files it makes (a run stage: its stamp)
    inputs: tuple[str, ...]  # the files it reads (made by earlier stages, or committed)
    argv: tuple[str, ...]  # the command after the interpreter: ("-m", "iql", "train", ...)
    entry: str  # the module argv runs (its import closure is `sources`)
    sources: tuple[str, ...] = ()  # the project files that command loads
    clear: tuple[str, ...] = ()  # folders emptied before the command (see `marker`)
    strays: str | None = None  # a folder whose entries other than d<r>/ are removed with them
    marker: str | None = None  # present while the command runs; a stage that finds it resumes
    copies: tuple[tuple[str, str], ...] = ()  # (made file, copy kept under results/)
    stamp: str | None = None  # touched once everything else is done
    once: bool = False  # made only when a target is missing (committed inputs)
    # run stages only: what they train, where
    group: str | None = None
    replicate: int | None = None  # dataset replicate (None: the group has one dataset)
    seeds: tuple[int, ...] = ()  # the seeds this stage trains or evaluates
    chunk: bool = False  # the seeds are a chunk of the budget's (<run folder>/seeds-a-b/)
    stop_at: int | None = None  # the step the stage trains to before the budget's end
    steps: int | None = None  # the steps this stage trains (from the previous stage's end)
    run_dir: str | None = None  # the folder holding its records

    @property
    def command(self) -> str:
        """The command, for people to read (nothing parses it)."""
        return " ".join(("python", *self.argv))

    def relocated(self, moves: dict[str, str]) -> StageSpec:
        """The same stage with every path that starts with a key of `moves` starting with its
        value instead (e.g. into a scratch folder)."""
        def move(path: str) -> str:
            for old, new in moves.items():
                if path.startswith(old):
                    return new + path[len(old):]
            return path

        def many(paths: tuple[str, ...]) -> tuple[str, ...]:
            return tuple(move(p) for p in paths)

        return dataclasses.replace(
            self, targets=many(self.targets), inputs=many(self.inputs), argv=many(self.argv),
            clear=many(self.clear), strays=None if self.strays is None else move(self.strays),
            marker=None if self.marker is None else move(self.marker),
            copies=tuple((move(a), move(b)) for a, b in self.copies),
            stamp=None if self.stamp is None else move(self.stamp),
            run_dir=None if self.run_dir is None else move(self.run_dir))

    def to_json(self) -> str:
        return json.dumps({"version": SPEC_VERSION, **dataclasses.asdict(self)}, indent=1) + "\n"


_FIELDS = {f.name: f for f in dataclasses.fields(StageSpec)}


class SpecError(ValueError):
    """A spec file that is not a stage spec of this version."""


def spec_from_json(text: str, where: str) -> StageSpec:
    """The spec a file holds; SpecError naming `where` and the problem otherwise."""
    try:
        data = json.loads(text)
    except ValueError as error:
        raise SpecError(f"{where}: not valid JSON ({error})") from None
    if not isinstance(data, dict) or data.get("version") != SPEC_VERSION:
        raise SpecError(f"{where}: not a version-{SPEC_VERSION} stage spec")
    data.pop("version")
    unknown = sorted(set(data) - set(_FIELDS))
    if unknown:
        raise SpecError(f"{where}: unknown field {unknown[0]!r}")
    missing = [n for n, f in _FIELDS.items() if n not in data
               and f.default is dataclasses.MISSING]
    if missing:
        raise SpecError(f"{where}: missing field {missing[0]!r}")
    for name, value in data.items():
        if isinstance(value, list):
            data[name] = tuple(tuple(v) if isinstance(v, list) else v for v in value)
    return StageSpec(**data)


def read_spec(path: str | Path) -> StageSpec:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise SpecError(f"{path}: cannot read ({error.strerror})") from None
    return spec_from_json(text, str(path))
