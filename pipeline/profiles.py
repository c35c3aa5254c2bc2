"""Read a profile's budgets from profiles.toml (the one file every stage reads)."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROFILES_FILE = ROOT / "profiles.toml"


def load_profile(name: str, path: Path = PROFILES_FILE) -> dict:
    """The settings of profile `name`; a KeyError names the known profiles."""
    with path.open("rb") as handle:
        profiles = tomllib.load(handle)
    if name not in profiles:
        raise KeyError(f"unknown profile {name!r}; known: {', '.join(profiles)}")
    return {"name": name, **profiles[name]}


def seed_list(spec: str) -> list[int]:
    """Seeds of an inclusive range "a-b" (or a single "a")."""
    first, _, last = spec.partition("-")
    lo, hi = int(first), int(last or first)
    if lo < 0 or hi < lo:
        raise ValueError(f"bad seed range {spec!r}")
    return list(range(lo, hi + 1))


def main(argv: list[str]) -> int:
    """`python -m pipeline.profiles PROFILE KEY` prints one setting (for the Makefile)."""
    if len(argv) != 2:
        print("usage: python -m pipeline.profiles PROFILE KEY", file=sys.stderr)
        return 2
    try:
        print(load_profile(argv[0])[argv[1]])
    except KeyError as error:
        print(f"error: {error.args[0]}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
