"""Read a profile's budgets from profiles.toml (standard library only, for the Makefile)."""

from __future__ import annotations

import difflib
import re
import sys
import tomllib
from pathlib import Path

from infra.cli import InputError
from infra.paths import ROOT

PROFILES_FILE = ROOT / "profiles.toml"
# The closed sets of keys of a profile and of one of its budgets.
PROFILE_KEYS = ("description", "expected_minutes", "data_seed", "experts", "unlabeled",
                "eval_episodes", "final_episodes", "budgets", "replay_steps", "groups",
                "curves_only", "curves_against", "resumable", "notebooks")
BUDGET_KEYS = ("seeds", "steps", "eval_every", "datasets", "seeds_per_stage",
               "steps_per_stage", "distinct_seeds")
EPISODE_BLOCK = 1000  # episodes a dataset part may hold (env.seeds.BLOCK; a test checks)
# Integer settings of a profile and their ranges (inclusive).
PROFILE_INTS = {"data_seed": (0, 10_000), "experts": (1, EPISODE_BLOCK),
                "unlabeled": (1, EPISODE_BLOCK), "eval_episodes": (1, 1000),
                "final_episodes": (0, EPISODE_BLOCK // 2),
                "replay_steps": (1, 10**9)}
PROFILE_BOOLS = ("curves_only", "resumable", "notebooks")


SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")  # of profiles, groups and datasets


def check_name(name: str, what: str) -> str:
    """`name` if it is a safe path component (letters, digits, _ and -, not starting with
    either), else ConfigError: such names become folders and make targets."""
    if not isinstance(name, str) or not SAFE_NAME.fullmatch(name):
        raise ConfigError(f"{what} {name!r} is not a safe name (letters, digits, _ and -; "
                          "a letter or digit first)")
    return name


class ConfigError(InputError, KeyError):
    """A malformed or unknown entry in a configuration file (one line: file, table, key): an
    input error to a command line (infra.cli), a KeyError to a lookup."""

    def __str__(self) -> str:
        return str(self.args[0])


def nearest(name: str, known: tuple[str, ...]) -> str:
    """"; did you mean 'x'?" for the known name closest to `name`, else the known names."""
    near = difflib.get_close_matches(name, known, n=1)
    return f"; did you mean {near[0]!r}?" if near else f" (known: {', '.join(known)})"


def unknown_keys(table: dict, known: tuple[str, ...], where: str) -> None:
    """ConfigError naming the first key of `table` outside `known`, with the nearest known
    key when one is close."""
    for key in table:
        if key not in known:
            raise ConfigError(f"{where}: unknown key {key!r}{nearest(key, known)}")


def read_toml(path: Path) -> dict:
    """The parsed TOML file; ConfigError naming the file if it is malformed or missing."""
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise ConfigError(f"{path}: {' '.join(str(error).split())}") from None


def load_profile(name: str, path: Path = PROFILES_FILE) -> dict:
    """The settings of profile `name`; ConfigError (also a KeyError) naming the known
    profiles, or an unknown key of the profile or of one of its budgets."""
    check_name(name, "profile")
    profiles = read_toml(path)
    if name not in profiles:
        raise ConfigError(f"unknown profile {name!r}; known: {', '.join(profiles)}")
    table = profiles[name]
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [{name}] is not a table")
    unknown_keys(table, PROFILE_KEYS, f"{path} [{name}]")
    budgets = table.get("budgets", {})
    if not isinstance(budgets, dict):
        raise ConfigError(f"{path} [{name}]: budgets must be a table")
    for budget_name, budget in budgets.items():
        if not isinstance(budget, dict):
            raise ConfigError(f"{path} [{name}] budgets.{budget_name}: not a table")
        unknown_keys(budget, BUDGET_KEYS, f"{path} [{name}] budgets.{budget_name}")
    check_values(table, profiles, f"{path} [{name}]")
    return {"name": name, **table}


def check_values(table: dict, profiles: dict, where: str) -> None:
    """ConfigError for a profile setting of the wrong type or out of its range (budgets are
    checked where they are read, by pipeline.grid.experiments.budget)."""
    for key, (low, high) in PROFILE_INTS.items():
        value = table.get(key)
        if key in table and (not isinstance(value, int) or isinstance(value, bool)
                             or not low <= value <= high):
            raise ConfigError(f"{where}: {key} must be an integer in [{low}, {high}], "
                              f"got {value!r}")
    for key in PROFILE_BOOLS:
        if key in table and not isinstance(table[key], bool):
            raise ConfigError(f"{where}: {key} must be true or false, got {table[key]!r}")
    minutes = table.get("expected_minutes", 0)
    if isinstance(minutes, bool) or not isinstance(minutes, int | float) or not minutes >= 0:
        raise ConfigError(f"{where}: expected_minutes must be a number >= 0")
    if not isinstance(table.get("description", ""), str):
        raise ConfigError(f"{where}: description must be a string")
    against = table.get("curves_against")
    if against is not None and against not in profiles:
        raise ConfigError(f"{where}: curves_against names no profile ({against!r}; known: "
                          f"{', '.join(profiles)})")


def main(argv: list[str]) -> int:
    """`python -m pipeline.grid.profiles PROFILE KEY [DEFAULT]` prints one setting (for the
    Makefile); DEFAULT is printed when the profile lacks KEY."""
    if len(argv) not in (2, 3):
        print("usage: python -m pipeline.grid.profiles PROFILE KEY [DEFAULT]", file=sys.stderr)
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
