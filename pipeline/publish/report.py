"""Writers for the figures (PNG + PDF) and tables (Markdown + LaTeX) the notebooks produce."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from infra.atomic import atomic_open, save_text
from infra.paths import results_dir
from pipeline.publish.notebook_inputs import check_declared_output


def save_figure(fig, profile: str, name: str) -> None:
    """Save a matplotlib figure as results/<profile>/figures/<name>.{png,pdf} (a notebook
    may write only the figures notebooks/inputs.toml says it makes). Returns nothing, so a
    notebook cell that ends with it shows no machine's paths."""
    check_declared_output("figures", name)
    out = results_dir(profile) / "figures"
    for ext in ("png", "pdf"):
        with atomic_open(out / f"{name}.{ext}", "wb") as handle:
            fig.savefig(handle, format=ext, dpi=150, bbox_inches="tight",
                        metadata={"CreationDate": None} if ext == "pdf" else None)


def latex_escape(text: str) -> str:
    """Escape LaTeX specials and the few non-ASCII symbols our labels use."""
    for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"),
                 ("#", r"\#"), ("±", r"$\pm$"), ("σ", r"$\sigma$"), ("ρ", r"$\rho$"),
                 ("−", "$-$"), ("–", "--"), ("×", r"$\times$"), ("≥", r"$\geq$"),
                 ("≤", r"$\leq$"), ("≈", r"$\approx$"), ("·", r"$\cdot$"), ("²", r"$^2$"),
                 ("<", r"$<$"), (">", r"$>$")):
        text = text.replace(a, b)
    if any(ord(c) > 127 for c in text):
        raise ValueError(f"no LaTeX form for the non-ASCII characters of {text!r}")
    return text


# Characters of table text (padding included) that fit the report's line at its table
# sizes (\small, \scriptsize) without wrapping; a wider table wraps its columns instead of
# being scaled down (pipeline.publish.paper_check fails a build with a table wider than its line).
LINE_CHARACTERS = 100
PADDING_CHARACTERS = 3  # the space between two columns, in characters


TYPEWRITER = 1.15  # a \texttt character is about this many text characters wide


def _visible(cell: str) -> float:
    """About how many text characters wide a LaTeX cell prints (commands and braces not
    counted, typewriter text counted wider)."""
    mono = sum(len(m) for m in re.findall(r"\\texttt\{([^}]*)\}", cell))
    text = re.sub(r"\\[a-zA-Z]+\*?", "", cell)
    return len(text.replace("{", "").replace("}", "").replace("$", "")) + (TYPEWRITER - 1) * mono


def latex_tabular(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """The lines of a booktabs table of LaTeX cells at its natural width when that fits the
    line, or else as a tabularx across the line whose columns wrap, each as wide as its
    longest cell asks (so no table is shrunk to fit)."""
    columns = list(zip(header, *rows, strict=True))
    widths = [max(_visible(str(c)) for c in column) for column in columns]
    # a column is never narrower than its longest word (which cannot wrap)
    floors = [max(_visible(word) for c in column for word in str(c).split() or [""])
              for column in columns]
    room = LINE_CHARACTERS - PADDING_CHARACTERS * len(widths)
    if sum(widths) <= room:
        begin, end = r"\begin{tabular}{" + "l" * len(header) + "}", r"\end{tabular}"
    else:
        spare = max(room - sum(floors), 0.0)
        wish = sum(w - f for w, f in zip(widths, floors, strict=True))
        weights = [f + (spare * (w - f) / wish if wish else 0.0)
                   for w, f in zip(widths, floors, strict=True)]
        shares = [len(widths) * w / sum(weights) for w in weights]
        spec = "".join(rf">{{\raggedright\arraybackslash\hsize={f:.3f}\hsize}}X"
                       for f in shares)
        begin, end = r"\begin{tabularx}{\linewidth}{" + spec + "}", r"\end{tabularx}"
    return [begin, r"\toprule", " & ".join(header) + r" \\", r"\midrule",
            *(" & ".join(str(c) for c in row) + r" \\" for row in rows), r"\bottomrule", end]


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> list[str]:
    """The lines of a Markdown table."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(str(c) for c in row) + " |" for row in rows)]


def table_texts(header: Sequence[str], rows: Sequence[Sequence[object]]) -> dict[str, str]:
    """A table's files by extension: Markdown ("md") and a booktabs tabular ("tex")."""
    cells = [[str(c) for c in row] for row in rows]
    md = markdown_table(header, cells)
    tex = latex_tabular([latex_escape(h) for h in header],
                        [[latex_escape(c) for c in row] for row in cells])
    return {"md": "\n".join(md) + "\n", "tex": "\n".join(tex) + "\n"}


def save_table(
    header: Sequence[str], rows: Sequence[Sequence[object]], profile: str, name: str
) -> list[Path]:
    """Save a table as results/<profile>/tables/<name>.{md,tex} (booktabs tabular; a notebook
    may write only the tables notebooks/inputs.toml says it makes)."""
    check_declared_output("tables", name)
    out = results_dir(profile) / "tables"
    paths = []
    for ext, text in table_texts(header, rows).items():
        path = out / f"{name}.{ext}"
        save_text(path, text)
        paths.append(path)
    return paths
