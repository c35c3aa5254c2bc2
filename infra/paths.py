"""Where things live in the repository: the results tree, generated data, stored references."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The records of a run's one-off final evaluation (<run records' stem>.final.jsonl): beside
# its periodic records, never read as a step of its learning curve.
FINAL_SUFFIX = ".final.jsonl"


def results_dir(profile: str) -> Path:
    """results/<profile>/ of the repository."""
    return ROOT / "results" / profile


def data_dir(profile: str) -> Path:
    """data/<profile>/ (generated, not committed)."""
    return ROOT / "data" / profile


def stored_dir(profile: str) -> Path:
    """Where the accepted results of a profile are kept (committed)."""
    return ROOT / "results" / "stored" / profile


def repo_relative(path: str | Path) -> str:
    """`path` relative to the repository when it lies inside it (so files that record it do
    not depend on where the repository is checked out), else absolute."""
    resolved = Path(path).resolve()
    try:
        return str(resolved.relative_to(ROOT))
    except ValueError:
        return str(resolved)
