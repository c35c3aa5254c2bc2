"""Collect every group's evaluation records of a profile into results/<profile>/summary.json."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from infra.atomic import save_json
from infra.paths import results_dir
from pipeline.aggregate import group_summary, load_group

# group name -> directory under results/<profile>/runs/ holding its *.jsonl records
GROUPS = {
    "otr10": "iql-otr10",
    "otr1": "iql-otr1",
    "true_reward": "iql-true-reward",
    "bc": "bc",
    "sac": "baselines/sac",
    "ddpg": "baselines/ddpg",
    "zero": "reference/zero",
    "random": "reference/random",
    "expert": "reference/expert",
}
LABELS = {
    "otr10": "OTR + IQL (10 demos)",
    "otr1": "OTR + IQL (1 demo)",
    "true_reward": "IQL, true reward",
    "bc": "BC",
    "sac": "SAC (online)",
    "ddpg": "DDPG (online)",
    "zero": "zero action",
    "random": "uniform random",
    "expert": "scripted expert",
}


def build_summary(profile: str) -> dict:
    """Summaries of every group found; groups without records are listed as missing."""
    runs = results_dir(profile) / "runs"
    groups, missing = {}, []
    for name, sub in GROUPS.items():
        directory = runs / sub
        if not any(directory.rglob("*.jsonl")):
            missing.append(name)
            continue
        groups[name] = {"label": LABELS[name], "dir": f"runs/{sub}",
                        **group_summary(load_group(name, directory))}
    labelling = {}
    for demos in (10, 1):
        path = results_dir(profile) / f"otr_labels_{demos}.json"
        if path.exists():
            labelling[str(demos)] = json.loads(path.read_text())
    datasets = {}
    for key in ("experts", "unlabeled"):
        path = results_dir(profile) / "data" / f"{key}.json"
        if path.exists():
            datasets[key] = json.loads(path.read_text())["normalized_returns"]
    return {"profile": profile, "groups": groups, "missing": missing,
            "otr_labelling": labelling, "datasets": datasets}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.summary")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--out", type=Path, help="default: results/<profile>/summary.json")
    args = parser.parse_args(argv)
    try:
        summary = build_summary(args.profile)
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    save_json(args.out or results_dir(args.profile) / "summary.json", summary)
    for name, g in summary["groups"].items():
        f = g["final"]
        print(f"{name:12s} final {f['mean']:.3f} ± {f['std']:.3f} "
              f"(n={f['n']}, step {g['final_step']})")
    if summary["missing"]:
        print(f"missing groups: {', '.join(summary['missing'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
