"""Keep the README's results block equal to the stored standard claims table.

`python -m pipeline.readme` rewrites the text between the README's `<!-- results:begin -->`
and `<!-- results:end -->` markers from results/<profile>/claims.md; `--check` exits 1 if
the README differs from what it would write (run by `make test`).
"""

from __future__ import annotations

import sys
from pathlib import Path

from infra.atomic import atomic_open
from infra.cli import InputError, OneLineParser, entry_point
from infra.paths import ROOT, results_dir

README = ROOT / "README.md"
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
SPECIFICITY = "## Which controls pass the same rule"


def results_block(claims_md: str, profile: str) -> str:
    """The claims table of claims.md (its title dropped) with a pointer to its source."""
    lines = claims_md.strip().splitlines()
    if SPECIFICITY in lines:  # the specificity table stays in claims.md (linked)
        lines = lines[:lines.index(SPECIFICITY)]
        lines = [*lines[:len(lines) - (lines[-1] == "")], "", "Which controls pass the same "
                 f"rules: [`results/{profile}/claims.md`](results/{profile}/claims.md)."]
    body = [line for line in lines if not line.startswith("# ")]
    source = f"results/{profile}/claims.md"
    return "\n".join([BEGIN, f"*Generated from [`{source}`]({source}) by "
                      "`python -m pipeline.readme`; do not edit by hand.*", *body, END])


def updated(readme: str, block: str) -> str:
    """`readme` with its results block replaced by `block`."""
    if readme.count(BEGIN) != 1 or readme.count(END) != 1:
        raise ValueError(f"README must hold exactly one {BEGIN} ... {END} block")
    head, rest = readme.split(BEGIN)
    _, tail = rest.split(END)
    return head + block + tail


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.readme")
    parser.add_argument("--profile", default="standard")
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 if stale")
    parser.add_argument("--readme", type=Path, default=README)
    args = parser.parse_args(argv)
    claims = results_dir(args.profile) / "claims.md"
    if not claims.is_file():
        raise InputError(f"{claims} does not exist (run make reproduce first)")
    text = args.readme.read_text()
    new = updated(text, results_block(claims.read_text(), args.profile))
    if args.check:
        if new != text:
            raise InputError(f"{args.readme} is out of date with {claims} "
                             "(run python -m pipeline.readme)")
        print(f"{args.readme.name}: results block matches {claims.relative_to(ROOT)}")
        return 0
    with atomic_open(args.readme, "w") as handle:
        handle.write(new)
    print(f"{args.readme.name}: results block rewritten from {claims.relative_to(ROOT)}")
    return 0



if __name__ == "__main__":
    sys.exit(main())
