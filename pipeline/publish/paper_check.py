"""Check a built report: it compiled, no reference or citation is undefined, no label is
defined twice, and every figure and table it names exists in the profile's results.

`python -m pipeline.publish.paper_check --profile P --build build/paper/P` exits 1 with one line per
problem.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from infra.cli import OneLineParser, entry_point
from infra.paths import ROOT, results_dir

REPORT_TEX = ROOT / "paper" / "report.tex"
_UNDEFINED = re.compile(r"(Reference|Citation)\s+`([^']+)'\s+on\s+page\s+\d+\s+undefined"
                        r"|There\s+were\s+undefined\s+references")
_MULTIPLY = re.compile(r"Label\s+`([^']+)'\s+multiply\s+defined"
                       r"|There\s+were\s+multiply-defined\s+labels")
_MISSING_FILE = re.compile(r"File\s+`([^']+)'\s+not\s+found")
_FIGURE = re.compile(r"\\includegraphics(?:\[[^\]]*\])?\{([^}]+)\}")
_TABLE = re.compile(r"\\resulttable\{([^}]+)\}")
_GENERATED = re.compile(r"\\generated\{([^}]+)\}")


def strip_comments(tex: str) -> str:
    """LaTeX source without its % comments."""
    return re.sub(r"(?<!\\)%.*", "", tex)


_IF_EXISTS = re.compile(r"\\IfFileExists\{([^}]+)\}\{")


def without_absent_branches(tex: str, root: Path = ROOT) -> str:
    """`tex` without the first branch of each `\\IfFileExists{path}{...}{...}` whose path
    (relative to `root`) does not exist: what such a branch includes is not required."""
    out, at = [], 0
    for m in _IF_EXISTS.finditer(tex):
        if m.start() < at:  # inside a branch already dropped
            continue
        if (root / m.group(1)).exists():
            continue
        depth, end = 1, m.end()
        while depth and end < len(tex):
            depth += {"{": 1, "}": -1}.get(tex[end], 0) if tex[end - 1] != "\\" else 0
            end += 1
        out.append(tex[at:m.end()])
        at = end - 1  # keep the closing brace
    return "".join(out) + tex[at:]


def named_files(tex: str, results: Path, every_branch: bool = False) -> list[Path]:
    """The figure, table and generated files that `tex` includes, under `results` (a figure
    named by a path with a folder, e.g. another profile's, is relative to the repository),
    except those of an `\\IfFileExists` branch whose file does not exist (unless
    `every_branch`)."""
    tex = strip_comments(tex)
    if not every_branch:
        tex = without_absent_branches(tex)
    files = [ROOT / name if "/" in name else results / "figures" / name
             for name in _FIGURE.findall(tex)]
    files += [results / "tables" / f"{name}.tex" for name in _TABLE.findall(tex)]
    files += [results / "paper" / name for name in _GENERATED.findall(tex)]
    return files


def problems(profile: str, build: Path, tex_path: Path = REPORT_TEX) -> list[str]:
    """Every problem found with the report built in `build` for `profile`."""
    found = []
    pdf, log = build / "report.pdf", build / "report.log"
    if not pdf.is_file() or pdf.stat().st_size == 0:
        found.append(f"{pdf} was not written")
    if not log.is_file():
        return [*found, f"{log} does not exist: the report was not compiled"]
    text = log.read_text(errors="replace")
    joined = "".join(text.splitlines())  # TeX wraps long log lines, even inside a word
    missing = sorted(set(_MISSING_FILE.findall(joined)))
    found += [f"LaTeX could not find {name}" for name in missing]
    error = re.search(r"^(! |\S+\.tex:\d+: )(.*)$", text, re.MULTILINE)
    if error:  # the run stopped there: its undefined references are only a consequence
        found.append(f"LaTeX stopped on an error: {error.group(2).strip()} (see {log})")
    else:
        for m in _UNDEFINED.finditer(joined):
            found.append(f"undefined {m.group(1).lower()} {m.group(2)}" if m.group(1)
                         else "LaTeX reports undefined references")
        for m in _MULTIPLY.finditer(joined):
            found.append(f"label {m.group(1)} is defined more than once" if m.group(1)
                         else "LaTeX reports multiply-defined labels")
    for path in named_files(tex_path.read_text(), results_dir(profile)):
        if not path.is_file():
            found.append(f"the report includes {path.relative_to(ROOT)}, which does not exist")
    return found


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.publish.paper_check")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--build", required=True, type=Path, help="latexmk output folder")
    args = parser.parse_args(argv)
    found = problems(args.profile, args.build)
    for line in found:
        print(f"error: {line}", file=sys.stderr)
    if not found:
        print(f"paper: {args.build / 'report.pdf'} compiled with no undefined references; "
              f"every included file exists")
    return 1 if found else 0



if __name__ == "__main__":
    sys.exit(main())
