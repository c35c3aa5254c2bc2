"""Compute the verdict of each claim in paper/claims.toml from a profile's summary.json."""

from __future__ import annotations

import sys
import tomllib

import numpy as np

from infra.atomic import atomic_open, save_json
from infra.cli import InputError, OneLineParser, run_cli
from infra.jsonl import read_json
from infra.paths import ROOT, results_dir
from pipeline.stats import bootstrap_ci, difference_ci

CLAIMS_FILE = ROOT / "paper" / "claims.toml"
HOLDS, FAILS, UNSURE = "holds", "does not hold", "inconclusive"


def per_seed_statistic(group: dict, statistic: str) -> np.ndarray:
    """A per-seed quantity of a group summary."""
    if statistic == "final_full_length":
        return np.asarray(group["final_full_length_per_seed"])
    if statistic == "final":
        return np.asarray(group["final_per_seed"])
    if statistic == "early_fraction_of_final":
        # Score at the first evaluation at or after a quarter of training, over the final score.
        curve = np.asarray(group["curve_per_seed"])
        steps = np.asarray(group["curve"]["steps"])
        early = int(np.argmax(steps >= steps[-1] / 4))
        return curve[:, early] / np.maximum(curve[:, -1], 1e-9)
    raise ValueError(f"unknown statistic {statistic!r}")


def judge(claim: dict, groups: dict) -> dict:
    """The claim with our estimate, its 95 % CI and a computed verdict."""
    kind = claim["kind"]
    names = (claim.get("group"), claim.get("a"), claim.get("b"))
    missing = [g for g in names if g and g not in groups]
    if missing:
        return {**claim, "ours": None, "verdict": UNSURE, "note": f"no results for {missing}"}
    if kind == "band":
        values = np.asarray(groups[claim["group"]]["final_per_seed"])
        low, high = bootstrap_ci(values, np.mean)
        lo_band = claim["paper_value"] - claim["tolerance"]
        hi_band = claim["paper_value"] + claim["tolerance"]
        inside, outside = lo_band <= low and high <= hi_band, high < lo_band or low > hi_band
        estimate = float(values.mean())
    elif kind == "at_least":
        values = per_seed_statistic(groups[claim["group"]], claim["statistic"])
        low, high = bootstrap_ci(values, np.mean)
        inside, outside = low >= claim["threshold"], high < claim["threshold"]
        estimate = float(values.mean())
    elif kind == "difference":
        a = np.asarray(groups[claim["a"]]["final_per_seed"])
        b = np.asarray(groups[claim["b"]]["final_per_seed"])
        estimate, low, high = difference_ci(a, b)
        if claim["relation"] == "greater":
            inside, outside = low > 0, high < 0
        else:
            m = claim["margin"]
            inside, outside = -m <= low and high <= m, high < -m or low > m
    else:
        raise ValueError(f"unknown claim kind {kind!r}")
    verdict = HOLDS if inside else FAILS if outside else UNSURE
    return {**claim, "ours": estimate, "ci_low": float(low), "ci_high": float(high),
            "verdict": verdict}


def claims_markdown(results: list[dict], profile: str) -> str:
    lines = [
        f"# Claims of the paper vs this reproduction (profile `{profile}`)",
        "",
        "Ours: mean over seeds with a percentile-bootstrap 95 % CI; verdicts are computed by",
        "`pipeline/claims.py` from `summary.json` with the rules in `paper/claims.toml`.",
        "",
        "| claim | paper | ours (95 % CI) | verdict |",
        "|---|---|---|---|",
    ]
    for r in results:
        ours = "n/a"
        if r["ours"] is not None:
            ours = f"{r['ours']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}]"
        lines.append(f"| {r['text']} | {r['paper']} | {ours} | **{r['verdict']}** |")
    return "\n".join(lines) + "\n"


def load_claims(path=CLAIMS_FILE) -> list[dict]:
    """The claims of paper/claims.toml; InputError naming a malformed entry."""
    try:
        with open(path, "rb") as handle:
            claims = tomllib.load(handle)["claim"]
    except (OSError, KeyError, tomllib.TOMLDecodeError) as error:
        raise InputError(f"{path}: cannot read the claims ({error})") from None
    for c in claims:
        missing = [k for k in ("id", "text", "kind", "paper") if k not in c]
        if missing:
            raise InputError(f"{path}: claim {c.get('id', '?')!r} lacks {missing}")
    return claims


def _main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.claims")
    parser.add_argument("--profile", required=True)
    args = parser.parse_args(argv)
    summary = read_json(results_dir(args.profile) / "summary.json")
    if "groups" not in summary:
        raise InputError(f"{results_dir(args.profile) / 'summary.json'} has no groups")
    groups = summary["groups"]
    claims = load_claims()
    results = [judge(claim, groups) for claim in claims]
    save_json(results_dir(args.profile) / "claims.json", results)
    with atomic_open(results_dir(args.profile) / "claims.md", "w") as handle:
        handle.write(claims_markdown(results, args.profile))
    print(claims_markdown(results, args.profile))
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_cli(_main, argv)


if __name__ == "__main__":
    sys.exit(main())
