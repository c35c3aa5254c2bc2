"""`make check`: compare a regenerated summary.json with the stored one, within tolerances.

Tolerances come from results/tolerances.toml: tight for deterministic stages (datasets, OTR
labels, reference policies), statistical for training (the stored 95 % CI, widened).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tomllib
from pathlib import Path

from infra.paths import ROOT, results_dir

TOLERANCES = ROOT / "results" / "tolerances.toml"
DETERMINISTIC_GROUPS = ("zero", "random", "expert")


def stored_dir(profile: str) -> Path:
    """Where the accepted results of a profile are kept (committed)."""
    return ROOT / "results" / "stored" / profile


def compare(ours: dict, stored: dict, tolerances: dict) -> list[str]:
    """Human-readable failures; empty when everything is within tolerance."""
    failures: list[str] = []

    def close(name: str, a: float, b: float, rtol: float, atol: float) -> None:
        if not math.isclose(a, b, rel_tol=rtol, abs_tol=atol):
            failures.append(f"{name}: got {a:.6g}, stored {b:.6g} (rtol {rtol}, atol {atol})")

    det, otr, train = tolerances["deterministic"], tolerances["otr"], tolerances["training"]
    for name in sorted(set(stored["groups"]) | set(ours["groups"])):
        if name not in ours["groups"]:
            failures.append(f"{name}: missing from the regenerated results")
            continue
        if name not in stored["groups"]:
            failures.append(f"{name}: not in the stored results")
            continue
        a, b = ours["groups"][name], stored["groups"][name]
        if a["final_step"] != b["final_step"] or a["seeds"] != b["seeds"]:
            failures.append(f"{name}: seeds/steps differ from the stored run")
            continue
        if name in DETERMINISTIC_GROUPS:
            for k, (x, y) in enumerate(zip(a["final_per_seed"], b["final_per_seed"], strict=True)):
                close(f"{name} seed {b['seeds'][k]} final", x, y, det["rtol"], det["atol"])
            continue
        half_width = (b["final"]["mean_ci_high"] - b["final"]["mean_ci_low"]) / 2
        allowed = train["ci_factor"] * half_width + train["atol"]
        diff = abs(a["final"]["mean"] - b["final"]["mean"])
        if diff > allowed:
            failures.append(
                f"{name} final mean: got {a['final']['mean']:.4f}, stored "
                f"{b['final']['mean']:.4f}, |diff| {diff:.4f} > allowed {allowed:.4f}"
            )
    for demos, b in stored.get("otr_labelling", {}).items():
        a = ours.get("otr_labelling", {}).get(demos)
        if a is None:
            failures.append(f"OTR labels ({demos} demos): missing from the regenerated results")
            continue
        for key in ("mean", "min", "max"):
            close(f"OTR {demos} demos reward {key}", a["rewards"][key], b["rewards"][key],
                  otr["rtol"], otr["atol"])
        if a.get("expert_wins") != b.get("expert_wins"):
            failures.append(f"OTR {demos} demos: winning experts differ")
    for key in ("experts", "unlabeled"):
        b = stored.get("datasets", {}).get(key)
        a = ours.get("datasets", {}).get(key)
        if b is None:
            continue
        if a is None:
            failures.append(f"dataset {key}: missing from the regenerated results")
            continue
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            close(f"dataset {key} episode {k} normalised return", x, y, det["rtol"], det["atol"])
    return failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.check")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--summary", type=Path, help="summary to check (default: regenerated)")
    args = parser.parse_args(argv)
    ours_path = args.summary or results_dir(args.profile) / "summary.json"
    stored_path = stored_dir(args.profile) / "summary.json"
    for path in (ours_path, stored_path):
        if not path.exists():
            print(f"error: {path} does not exist", file=sys.stderr)
            return 1
    with TOLERANCES.open("rb") as handle:
        tolerances = tomllib.load(handle)
    failures = compare(json.loads(ours_path.read_text()), json.loads(stored_path.read_text()),
                       tolerances)
    if failures:
        print(f"check {args.profile}: {len(failures)} value(s) outside tolerance")
        for line in failures:
            print(f"  {line}")
        return 1
    print(f"check {args.profile}: every value within the stored tolerances ({stored_path})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
