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
    """`python -m pipeline.profiles PROFILE KEY [DEFAULT]` prints one setting (for the
    Makefile); DEFAULT is printed when the profile lacks KEY."""
    if len(argv) not in (2, 3):
        print("usage: python -m pipeline.profiles PROFILE KEY [DEFAULT]", file=sys.stderr)
        return 2
    try:
        profile = load_profile(argv[0])
        print(profile[argv[1]] if len(argv) == 2 else profile.get(argv[1], argv[2]))
    except KeyError as error:
        print(f"error: {error.args[0]}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
