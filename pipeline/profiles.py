"""Read a profile's budgets from profiles.toml (standard library only, for the Makefile)."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

from infra.paths import ROOT

PROFILES_FILE = ROOT / "profiles.toml"


def load_profile(name: str, path: Path = PROFILES_FILE) -> dict:
    """The settings of profile `name`; a KeyError names the known profiles."""
    with path.open("rb") as handle:
        profiles = tomllib.load(handle)
    if name not in profiles:
        raise KeyError(f"unknown profile {name!r}; known: {', '.join(profiles)}")
    return {"name": name, **profiles[name]}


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
