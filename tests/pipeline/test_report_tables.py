"""Report tables are set at a readable size: a table that fits the line stays a plain
tabular, a wider one wraps its columns across the line (each at least as wide as its longest
word), and the report scales none down."""

import re

from infra.paths import ROOT
from pipeline.publish.report import LINE_CHARACTERS, latex_escape, latex_tabular


def test_a_narrow_table_keeps_its_natural_width():
    lines = latex_tabular(["setting", "value"], [["epsilon", "0.01"]])
    assert lines[0] == r"\begin{tabular}{ll}" and lines[-1] == r"\end{tabular}"


def test_a_wide_table_wraps_its_columns_across_the_line():
    header = ["method", "a long description of what was measured", "value"]
    rows = [["OTR + IQL (10 demos), SAC replay data", "x " * 40, "0.939 [0.936, 0.943]"]]
    lines = latex_tabular(header, rows)
    assert lines[0].startswith(r"\begin{tabularx}{\linewidth}") and lines[-1] == r"\end{tabularx}"
    shares = [float(x) for x in re.findall(r"\\hsize=([0-9.]+)\\hsize", lines[0])]
    assert len(shares) == 3 and abs(sum(shares) - 3) < 1e-2
    # the value column's longest word ("[0.936,") gets at least its width of the line
    room = LINE_CHARACTERS - 3 * 3
    assert shares[2] / 3 * room >= len("[0.936,") - 1e-9


def test_comparison_signs_are_set_in_math():
    assert latex_escape("n < 10, x > 2") == "n $<$ 10, x $>$ 2"


def test_the_report_scales_no_table_down():
    text = (ROOT / "paper" / "report.tex").read_text()
    assert "resizebox{\\linewidth}" not in text and "shrinktofit" not in text
    assert text.count(r"\fitcheck{") >= 10
