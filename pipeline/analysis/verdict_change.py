"""`python -m pipeline.analysis.verdict_change --profile table2 [--against standard]
[--check]`: each claim of a long profile beside the claim of the shorter profile that
applies the same rule to the same groups (same kind, groups and thresholds in
paper/claims.toml; the controls a rule also asks to beat may differ, and a note then names
both), with both estimates, intervals and verdicts, as
results/<profile>/tables/verdicts_against_<against>.{md,tex,json}.

It reads the two profiles' claims.json as written by pipeline.analysis.claims; a claim of the long
profile with no counterpart keeps its row with "--" on the short side.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

from infra.atomic import check_texts, save_text
from infra.cli import InputError, OneLineParser, entry_point
from infra.paths import results_dir
from pipeline.analysis.claims import claims_of, load_claims, read_results
from pipeline.grid.profiles import load_profile
from pipeline.publish.report import table_texts

RULE_FIELDS = ("kind", "a", "b", "group", "threshold", "paper_value", "tolerance", "margin")
HEADER = ("claim", "{short}: ours [95 % CI]", "{short}: verdict", "{long}: ours [95 % CI]",
          "{long}: verdict", "verdict changed", "note")


def signature(claim: dict) -> tuple:
    """What a claim's rule judges: its kind, groups and numbers (not its id or text)."""
    return tuple((k, json.dumps(claim.get(k), sort_keys=True)) for k in RULE_FIELDS)


def estimate(result: dict | None) -> str:
    """`ours [low, high]` of one judged claim; "--" where it has none."""
    if result is None or result.get("ours") is None:
        return "--"
    text = f"{result['ours']:.3f}"
    if result.get("ci_low") is not None:
        text += f" [{result['ci_low']:.3f}, {result['ci_high']:.3f}]"
    return text


def pair_rows(long_rules: Sequence[dict], long_results: Sequence[dict],
              short_rules: Sequence[dict], short_results: Sequence[dict]) -> list[dict]:
    """One row per judged claim of the long profile, with the short profile's result for the
    claim of the same signature (None if there is none)."""
    short_by_id = {r["id"]: r for r in short_results}
    counterpart = {signature(c): c for c in short_rules}
    rules = {c["id"]: c for c in long_rules}
    rows = []
    for result in long_results:
        if result["id"] not in rules:
            raise ValueError(f"claim {result['id']!r} is not in paper/claims.toml")
        rule = rules[result["id"]]
        twin = counterpart.get(signature(rule))
        short = None if twin is None else short_by_id.get(twin["id"])
        note = ""
        if twin is not None and twin.get("controls") != rule.get("controls"):
            note = (f"controls differ: {', '.join(twin.get('controls', [])) or 'none'} vs "
                    f"{', '.join(rule.get('controls', [])) or 'none'}")
        rows.append({"id": result["id"], "text": result["text"], "long": result,
                     "short": short, "short_id": None if short is None else short["id"],
                     "changed": None if short is None
                     else short["verdict"] != result["verdict"], "note": note})
    return rows


def table_rows(rows: Sequence[dict]) -> list[list[str]]:
    return [[r["text"], estimate(r["short"]),
             "--" if r["short"] is None else r["short"]["verdict"], estimate(r["long"]),
             r["long"]["verdict"], {None: "--", True: "yes", False: "no"}[r["changed"]],
             r["note"]]
            for r in rows]


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.analysis.verdict_change")
    parser.add_argument("--profile", required=True, help="the long profile (e.g. table2)")
    parser.add_argument("--against", help="the shorter profile (default: the profile's "
                        "curves_against row)")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if the "
                        "stored table differs from what would be written")
    args = parser.parse_args(argv)
    against = args.against or load_profile(args.profile).get("curves_against")
    if not against:
        raise InputError(f"profile {args.profile!r} names no curves_against profile; "
                         "pass --against")
    rules, _ = load_claims()
    long, short = read_results(args.profile), read_results(against)
    try:
        rows = pair_rows(claims_of(rules, args.profile), long, claims_of(rules, against), short)
    except ValueError as error:
        raise InputError(f"results/{args.profile}/claims.json: {error}") from None
    name = f"verdicts_against_{against}"
    out = results_dir(args.profile) / "tables"
    header = [h.format(short=against, long=args.profile) for h in HEADER]
    files = {out / f"{name}.{ext}": text
             for ext, text in table_texts(header, table_rows(rows)).items()}
    files[out / f"{name}.json"] = json.dumps({"profile": args.profile, "against": against, "rows": [
        {"id": r["id"], "against_id": r["short_id"], "verdict": r["long"]["verdict"],
         "against_verdict": None if r["short"] is None else r["short"]["verdict"],
         "changed": r["changed"]} for r in rows]}, indent=1) + "\n"
    if args.check:
        check_texts(files, f"python -m pipeline.analysis.verdict_change --profile {args.profile}")
        print(f"{out / name}.*: match the claims of {args.profile} and {against}")
        return 0
    for path, text in files.items():
        save_text(path, text)
    changed = sum(bool(r["changed"]) for r in rows)
    print(f"wrote {out}/{name}.{{md,tex,json}}: {len(rows)} claims, {changed} verdicts "
          f"changed from {against}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
