"""Keep the README's results blocks equal to the profiles' claims tables.

`python -m pipeline.publish.readme --profile P` rewrites the text between the README's
`<!-- results:P:begin -->` and `<!-- results:P:end -->` markers from results/P/claims.md
and, where the profile has one, its verdicts beside a shorter profile's
(results/P/tables/verdicts_against_*.md, pipeline.analysis.verdict_change); `--check` exits 1 if the
README differs from what it would write (run by `make test`); `--if-block` does nothing for
a profile the README has no block for.
"""

from __future__ import annotations

import sys
from pathlib import Path

from infra.atomic import check_texts, save_text
from infra.cli import InputError, OneLineParser, entry_point
from infra.paths import ROOT, results_dir

README = ROOT / "README.md"
SPECIFICITY = "## Which controls pass the same rule"


def markers(profile: str) -> tuple[str, str]:
    """The comment lines that open and close `profile`'s block."""
    return f"<!-- results:{profile}:begin -->", f"<!-- results:{profile}:end -->"


def results_block(claims_md: str, profile: str, beside: dict[str, str] | None = None) -> str:
    """The claims table of claims.md (its text left in claims.md) with a pointer to it; for a
    profile judged beside a shorter one (`beside`: shorter profile -> its verdicts_against
    Markdown table), those tables instead, with a pointer to the full claims table."""
    source = f"results/{profile}/claims.md"
    if beside:
        body = [f"Every verdict with its interval and note: [`{source}`]({source})."]
        for against, table in beside.items():
            path = f"results/{profile}/tables/verdicts_against_{against}.md"
            body += ["", f"Each claim beside the same rule on the `{against}` profile's runs "
                     f"([`{path}`]({path})):", "", *table.strip().splitlines()]
        source = "the files linked here"
    else:  # the claims table alone; its explanation and the specificity table stay linked
        lines = claims_md.strip().splitlines()
        if SPECIFICITY in lines:
            lines = lines[:lines.index(SPECIFICITY)]
        body = [line for line in lines if line.startswith("|")]
        body += ["", f"How each verdict is computed, and which controls pass the same rules: "
                 f"[`{source}`]({source})."]
        source = f"[`{source}`]({source})"
    begin, end = markers(profile)
    return "\n".join([begin, f"*Generated from {source} by "
                      f"`python -m pipeline.publish.readme --profile {profile}`; do not edit by "
                      "hand.*", "", *body, end])


def has_block(readme: str, profile: str) -> bool:
    return all(m in readme for m in markers(profile))


def updated(readme: str, block: str, profile: str) -> str:
    """`readme` with `profile`'s results block replaced by `block`."""
    begin, end = markers(profile)
    if readme.count(begin) != 1 or readme.count(end) != 1:
        raise ValueError(f"README must hold exactly one {begin} ... {end} block")
    head, rest = readme.split(begin)
    _, tail = rest.split(end)
    return head + block + tail


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.publish.readme")
    parser.add_argument("--profile", default="standard")
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 if stale")
    parser.add_argument("--if-block", action="store_true",
                        help="do nothing if the README has no block for the profile")
    parser.add_argument("--readme", type=Path, default=README)
    args = parser.parse_args(argv)
    text = args.readme.read_text()
    if args.if_block and not has_block(text, args.profile):
        print(f"{args.readme.name}: no results block for {args.profile}")
        return 0
    res = results_dir(args.profile)
    claims = res / "claims.md"
    if not claims.is_file():
        raise InputError(f"{claims} does not exist (run make reproduce first)")
    beside = {path.stem.removeprefix("verdicts_against_"): path.read_text()
              for path in sorted((res / "tables").glob("verdicts_against_*.md"))}
    try:
        new = updated(text, results_block(claims.read_text(), args.profile, beside),
                      args.profile)
    except ValueError as error:
        raise InputError(f"{args.readme}: {error}") from None
    if args.check:
        check_texts({args.readme: new},
                    f"python -m pipeline.publish.readme --profile {args.profile}")
        print(f"{args.readme.name}: results block matches {claims.relative_to(ROOT)}")
        return 0
    save_text(args.readme, new)
    print(f"{args.readme.name}: results block rewritten from {claims.relative_to(ROOT)}")
    return 0



if __name__ == "__main__":
    sys.exit(main())
