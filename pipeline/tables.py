"""Rows of the result tables, built from a summary and the experiment grid."""

from __future__ import annotations

import math

from pipeline.grid import Grid
from pipeline.stats import normalised_score

# The paper's numbers for the groups it reports (Table 2), as printed there.
PAPER_NUMBERS = {"otr10": "0.81 ± 0.08 (250k steps)", "sac": "0.79 ± 0.08 (100k, cited)",
                 "ddpg": "0.67 ± 0.08 (100k, cited; 0.76 in text)"}
COMPARISON_HEADER = ["method", "seeds", "gradient steps", "env. steps", "mean ± std",
                     "IQM [95 % CI]", "score", "500-step episodes", "paper"]


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def _score(summary: dict, value: float) -> str:
    """D4RL-style normalised score (0 = zero action, 100 = expert)."""
    groups = summary["groups"]
    if "zero" not in groups or "expert" not in groups:
        return "–"
    score = normalised_score(value, groups["zero"]["final"]["mean"],
                             groups["expert"]["final"]["mean"])
    return "–" if math.isnan(score) else f"{score:.1f}"


def comparison_rows(summary: dict, grid: Grid) -> list[tuple]:
    """One row per group with results, in the grid's order. Offline learners count gradient
    steps, online learners environment steps; reference policies neither."""
    rows = []
    for g in grid.groups:
        s = summary["groups"].get(g.name)
        if s is None:
            continue
        f = s["final"]
        step = f"{s['final_step']:,}"
        grad, env = (step, "–") if g.kind == "offline" else (
            ("–", step) if g.kind == "online" else ("–", "–"))
        rows.append((g.label, f["n"], grad, env, f"{f['mean']:.3f} ± {f['std']:.3f}",
                     f"{f['iqm']:.3f} [{_fmt(f['iqm_ci_low'])}, {_fmt(f['iqm_ci_high'])}]",
                     _score(summary, f["mean"]), f"{s['final_full_length']:.2f}",
                     PAPER_NUMBERS.get(g.name, "–")))
    return rows
