"""Writers for the figures (PNG + PDF) and tables (Markdown + LaTeX) the notebooks produce."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from infra.atomic import atomic_open
from infra.paths import results_dir


def save_figure(fig, profile: str, name: str) -> list[Path]:
    """Save a matplotlib figure as results/<profile>/figures/<name>.{png,pdf}."""
    out = results_dir(profile) / "figures"
    paths = []
    for ext in ("png", "pdf"):
        path = out / f"{name}.{ext}"
        with atomic_open(path, "wb") as handle:
            fig.savefig(handle, format=ext, dpi=150, bbox_inches="tight",
                        metadata={"CreationDate": None} if ext == "pdf" else None)
        paths.append(path)
    return paths


def latex_escape(text: str) -> str:
    """Escape LaTeX specials and the few non-ASCII symbols our labels use."""
    for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"),
                 ("#", r"\#"), ("±", r"$\pm$"), ("σ", r"$\sigma$"), ("ρ", r"$\rho$"),
                 ("−", "$-$"), ("–", "--"), ("×", r"$\times$"), ("≥", r"$\geq$"),
                 ("≤", r"$\leq$"), ("≈", r"$\approx$"), ("·", r"$\cdot$"), ("²", r"$^2$")):
        text = text.replace(a, b)
    if any(ord(c) > 127 for c in text):
        raise ValueError(f"no LaTeX form for the non-ASCII characters of {text!r}")
    return text


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> list[str]:
    """The lines of a Markdown table."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(str(c) for c in row) + " |" for row in rows)]


def save_table(
    header: Sequence[str], rows: Sequence[Sequence[object]], profile: str, name: str
) -> list[Path]:
    """Save a table as results/<profile>/tables/<name>.{md,tex} (booktabs tabular)."""
    out = results_dir(profile) / "tables"
    cells = [[str(c) for c in row] for row in rows]
    md = markdown_table(header, cells)
    tex = [r"\begin{tabular}{" + "l" * len(header) + "}", r"\toprule",
           " & ".join(latex_escape(h) for h in header) + r" \\", r"\midrule"]
    tex += [" & ".join(latex_escape(c) for c in row) + r" \\" for row in cells]
    tex += [r"\bottomrule", r"\end{tabular}"]
    paths = []
    for ext, lines in (("md", md), ("tex", tex)):
        path = out / f"{name}.{ext}"
        with atomic_open(path, "w") as handle:
            handle.write("\n".join(lines) + "\n")
        paths.append(path)
    return paths
