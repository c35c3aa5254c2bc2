"""The one command-line convention of every entry point.

Usage errors (bad or missing arguments) print one line and exit with status 2; input errors
(missing, corrupt or unwritable files, failed checks) print one line and exit with status 1.
Neither prints a traceback. Arguments are checked before any work is done.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn


class UsageError(Exception):
    """A bad command-line argument: one line on stderr, exit status 2."""


class InputError(ValueError):
    """A bad input file, an unwritable output or a failed check: one line, exit status 1."""


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors raise UsageError instead of printing the usage."""

    def error(self, message: str) -> NoReturn:  # type: ignore[override]
        raise UsageError(message)


def fail(message: str) -> NoReturn:
    """Stop with an input error (exit status 1)."""
    raise InputError(message)


def usage(message: str) -> NoReturn:
    """Stop with a usage error (exit status 2)."""
    raise UsageError(message)


def run_cli(body: Callable[[Sequence[str] | None], int],
            argv: Sequence[str] | None = None) -> int:
    """Run `body(argv)` under the convention; returns the exit status."""
    try:
        return body(argv)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except (InputError, OSError, ValueError, MemoryError) as error:
        message = str(error) or type(error).__name__
        if isinstance(error, OSError) and error.filename is not None and error.strerror:
            message = f"{error.filename}: {error.strerror}"
        print(f"error: {' '.join(message.split())}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


def entry_point(body: Callable[[Sequence[str] | None], int]) -> Callable[..., int]:
    """Decorate a CLI body `body(argv) -> status` into `main(argv=None) -> status` that
    follows the convention (see `run_cli`)."""

    @functools.wraps(body)
    def main(argv: Sequence[str] | None = None) -> int:
        return run_cli(body, argv)

    return main


def bounded_int(low: int | None = None, high: int | None = None,
                what: str = "value") -> Callable[[str], int]:
    """An argparse type: an integer in [low, high] (either bound may be open)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        check_range(what, value, low, high, exc=argparse.ArgumentTypeError)
        return value

    parse.__name__ = "int"
    return parse


def bounded_float(low: float | None = None, high: float | None = None, what: str = "value",
                  *, open_low: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite float in [low, high] ((low, high] with open_low)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        check_range(what, value, low, high, open_low=open_low, exc=argparse.ArgumentTypeError)
        return value

    parse.__name__ = "float"
    return parse


def check_range(what: str, value: float, low: float | None = None, high: float | None = None,
                *, open_low: bool = False, exc: type[Exception] = ValueError) -> None:
    """Raise `exc` naming `what` unless `value` is finite and inside the bounds."""
    if isinstance(value, float) and not math.isfinite(value):
        raise exc(f"{what} must be finite, got {value}")
    below = low is not None and (value <= low if open_low else value < low)
    above = high is not None and value > high
    if below or above:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise exc(f"{what} must be in {'(' if open_low else '['}{lo}, {hi}], got {value:g}")


positive_int = bounded_int(1)
seed_int = bounded_int(0, 999, "seed")


def option_field(default: Any, help: str, *, low: float | None = None,  # noqa: A002
                 high: float | None = None, open_low: bool = False, **meta: Any) -> Any:
    """A dataclass field with its help text and bounds in its metadata, which
    `add_dataclass_options` (the command line) and `check_fields` (every value) read; extra
    keys (`aliases`, `choices`, `parse`, `required`, ...) are kept as they are. A field whose
    default is None names its number type in `kind`."""
    kind = type(default) if default is not None else float if isinstance(low, float) else int
    return dataclasses.field(default=default, metadata={
        "help": help, "low": low, "high": high, "open_low": open_low, "kind": kind, **meta})


def settings_fields(obj: object) -> dict[str, Any]:
    """The fields of a dataclass instance as a settings dict (tuples as lists), leaving out
    those declared with `omit_at_default=True` while they hold their default: a field added
    after runs were made then leaves those runs' stored settings valid."""
    out = {}
    for f in dataclasses.fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if f.metadata.get("omit_at_default") and value == f.default:
            continue
        out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def option_name(field_name: str) -> str:
    return "--" + field_name.replace("_", "-")


def add_dataclass_options(parser: argparse.ArgumentParser, cls: type, *,
                          exclude: Sequence[str] = ()) -> None:
    """One option per field of a dataclass of scalars (bool, int, float, str, tuple of int).

    A field's metadata may carry `help`, `choices`, and `low`/`high`/`open_low` bounds; the
    default is the dataclass's (a field whose default is None names its type in `kind`, int
    or float, and is then optional). Optional keys: `aliases` (extra option strings, e.g.
    ("--hidden",)), `required` (no default: the option must be given) and `parse` (an argparse
    type replacing the one derived from the default). Values are bound-checked again when the
    dataclass is built.
    """
    defaults = cls()
    for f in dataclasses.fields(cls):
        if f.name in exclude or not f.init:
            continue
        meta: dict[str, Any] = dict(f.metadata)
        default = getattr(defaults, f.name)
        help_text = meta.get("help", "")
        notes = []
        if not meta.get("required") and default is not None:
            shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
            notes.append(f"default {shown}")
        if meta.get("low") is not None or meta.get("high") is not None:
            lo = "-inf" if meta.get("low") is None else f"{meta['low']:g}"
            hi = "inf" if meta.get("high") is None else f"{meta['high']:g}"
            notes.append(f"in {'(' if meta.get('open_low') else '['}{lo}, {hi}]")
        if notes:
            help_text = f"{help_text} ({'; '.join(notes)})".strip()
        names = [option_name(f.name), *meta.get("aliases", ())]
        name = names[0]
        kw: dict[str, Any] = {"help": help_text, "dest": f.name}
        kw.update({"required": True} if meta.get("required") else {"default": default})
        number = meta.get("kind") if default is None else type(default)
        if "parse" in meta:
            parser.add_argument(*names, type=meta["parse"], **kw)
        elif number is bool:
            parser.add_argument(*names, action=argparse.BooleanOptionalAction, **kw)
        elif number is int:
            parser.add_argument(*names, type=bounded_int(meta.get("low"), meta.get("high"), name),
                                **kw)
        elif number is float:
            parse = bounded_float(meta.get("low"), meta.get("high"), name,
                                  open_low=meta.get("open_low", False))
            parser.add_argument(*names, type=parse, **kw)
        elif isinstance(default, tuple):
            parser.add_argument(*names, type=int_tuple(name), **kw)
        elif isinstance(default, str) or default is None:
            parser.add_argument(*names, choices=meta.get("choices"), **kw)
        else:
            raise TypeError(f"{cls.__name__}.{f.name}: no option for {type(default).__name__}")


def dataclass_from_args(cls: type, args: argparse.Namespace, **overrides: Any) -> Any:
    """Build `cls` from the options `add_dataclass_options` added (ValueError -> UsageError)."""
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(cls)
              if f.init and hasattr(args, f.name)}
    values.update(overrides)
    try:
        return cls(**values)
    except ValueError as error:
        raise UsageError(str(error)) from None


def check_fields(obj: object) -> None:
    """Bound-check every numeric field of a dataclass instance against its metadata (NaN and
    infinity always fail), and every string field against its `choices`."""
    for f in dataclasses.fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        meta = f.metadata
        choices = meta.get("choices")
        if choices is not None and isinstance(value, str) and value not in choices:
            raise ValueError(f"{f.name} must be one of {tuple(choices)}, got {value!r}")
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        check_range(f.name, value, meta.get("low"), meta.get("high"),
                    open_low=meta.get("open_low", False))


def int_tuple(what: str) -> Callable[[str], tuple[int, ...]]:
    """An argparse type: comma-separated positive integers, e.g. 256,256."""

    def parse(text: str) -> tuple[int, ...]:
        try:
            values = tuple(int(s) for s in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what}: bad list {text!r} (use e.g. 256,256)")\
                from None
        if not values or min(values) < 1:
            raise argparse.ArgumentTypeError(f"{what}: entries must be >= 1, got {text!r}")
        return values

    parse.__name__ = "list"
    return parse
