"""Seed lists on the command line: '0-9', '3', '0,2,5' or '0-4,7'."""

from __future__ import annotations

import re

MAX_SEED = 999


def parse_seed_list(text: str, max_seed: int = MAX_SEED) -> list[int]:
    """Sorted distinct seeds in [0, max_seed]; ValueError naming the problem otherwise.

    Bounds are checked before a range is expanded, so a huge range fails at once.
    """
    seeds: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise ValueError(f"bad seed range {text!r} (use e.g. 0-9 or 0,3,5)")
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if hi < lo:
            raise ValueError(f"bad seed range {part.strip()!r}: end before start")
        if hi > max_seed:
            raise ValueError(f"seeds must be in [0, {max_seed}], got {hi}")
        seeds.extend(range(lo, hi + 1))
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seed list {text!r} repeats a seed")
    return sorted(seeds)
