"""Rows of the result tables, built from a summary and the experiment grid."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np

from pipeline.analysis.aggregate import final_units, group_score
from pipeline.analysis.stats import MIN_BOOTSTRAP_N, difference_ci
from pipeline.grid.experiments import Grid, Group
from pipeline.grid.kinds import LabellerKind

# The paper's Table 2 (and DDPG's number in its text) as values on SurRoL's reward scale, for
# placing them on the authors' task's zero-action-to-oracle range in the report. The groups
# that reproduce a row carry its number themselves (`paper`, `paper_value` in
# experiments.toml).
PAPER_TABLE2 = {"otr": 0.81, "sac": 0.79, "ddpg": 0.67, "ddpgtext": 0.76}
COMPARISON_HEADER = ["method", "seeds", "gradient steps", "env. steps", "mean ± std",
                     "IQM [95 % CI]", "score", "500-step episodes", "paper"]


def _cell(value: float | None, digits: int = 3, missing: str = "–") -> str:
    return missing if value is None else f"{value:.{digits}f}"


def _score(summary: dict, value: float, task: str) -> str:
    """D4RL-style normalised score (0 = zero action, 100 = expert, both on `task`)."""
    return _cell(group_score(summary["groups"], value, task=task), 1)


def comparison_rows(summary: dict, grid: Grid, task: str = "square") -> list[tuple]:
    """One row per group on `task` with results, in the grid's order with the reference
    policies last (one task per table: tasks differ in their reward). Offline learners count
    gradient steps, online learners environment steps; reference policies neither."""
    rows = []
    for g in sorted(grid.groups, key=lambda g: not g.learner_kind.trains):
        s = summary["groups"].get(g.name)
        if s is None or g.task != task:
            continue
        f = s["final"]
        step = f"{s['final_step']:,}"
        unit = g.learner_kind.step_abbrev
        grad, env = (step if unit == "grad." else "–"), (step if unit == "env." else "–")
        iqm_text = (f"{f['iqm']:.3f} [{_cell(f['iqm_ci_low'])}, {_cell(f['iqm_ci_high'])}]"
                    if f.get("iqm_ci_low") is not None else
                    f"{f['iqm']:.3f} (no interval at n < {MIN_BOOTSTRAP_N})")
        paper = g.paper or "–"
        if g.paper_value is not None:  # the paper's number on this task's score scale too
            paper_score = group_score(summary["groups"], g.paper_value, task=task)
            if paper_score is not None:  # an assumption: the paper does not define its scale
                paper += f"; score {paper_score:.0f} if its [0, 1] is return / 500"
        rows.append((g.label, f["n"], grad, env, f"{f['mean']:.3f} ± {f['std']:.3f}",
                     iqm_text,
                     _score(summary, f["mean"], task), f"{s['final_full_length']:.2f}",
                     paper))
    return rows


DIAGNOSTICS_HEADER = ["labels", "reward range", "Pearson per step", "Spearman per episode",
                      "R² of return on length", "within-episode spread / true"]
CONTROLS_HEADER = ["difference", "units", "estimate [95 % CI]", "interval", "score"]


def diagnostics_rows(summary: dict) -> list[tuple]:
    """One row per labelled dataset (replicate 0 of each): what its labels carry beyond
    survival (contract/labels.py); each dataset's rows end with its true reward's own row."""
    rows: list[tuple] = []
    by_dataset: dict[str, list[tuple[str, dict]]] = {}
    for key, lab in summary["labelling"].items():
        if re.search(r"-r\d+/", key):  # replicates 1, 2, ...: replicate 0 stands for them
            continue
        if lab.get("diagnostics") is not None:
            by_dataset.setdefault(key.split("/", 1)[0], []).append((key, lab["diagnostics"]))
    for dataset, entries in by_dataset.items():
        for key, d in entries:
            rows.append((key, f"[{d['reward_min']:.2f}, {d['reward_max']:.2f}]",
                         _cell(d["per_step"]["pearson"]),
                         _cell(d["per_episode_return"]["spearman"]),
                         _cell(d["return_on_length_r2"]),
                         _cell(d["within_episode_spread_vs_true"])))
        true_r2 = entries[0][1]["true_return_on_length_r2"]
        rows.append((f"{dataset}/true reward", "–", "1.000", "1.000", _cell(true_r2), "1.000"))
    return rows


def control_differences(summary: dict, method: str, controls: list[str]) -> list[dict]:
    """`method` minus each control's final normalised return, with a 95 % CI over the
    groups' independent units (aggregate.final_units: dataset seeds for groups trained on
    several dataset replicates, else training seeds; paired t where the two share their
    units, Welch otherwise), and the same in score points (None without the task's zero and
    expert groups). A control whose units differ from the method's (one dataset against
    several), or whose task differs, is left out: the two are not on one scale."""
    groups = summary["groups"]
    out: list[dict] = []
    if method not in groups:
        return out
    a = groups[method]
    xa, ids_a, over = final_units(a)
    per_point = group_score(groups, 1.0, difference=True, task=a.get("task"))
    for control in controls:
        if control not in groups:
            continue
        b = groups[control]
        xb, ids_b, over_b = final_units(b)
        if over_b != over or b.get("task") != a.get("task"):
            continue
        d, low, high, how = difference_ci(xa, xb, ids_a, ids_b)
        low, high = (v if math.isfinite(v) else None for v in (low, high))
        points = None if per_point is None else tuple(
            None if v is None else v * per_point for v in (d, low, high))
        out.append({"method": method, "control": control, "label": f"{a['label']} − "
                    f"{b['label']}", "units": f"{len(ids_a)} vs {len(ids_b)} {over}",
                    "task": a.get("task"), "difference": (d, low, high), "how": how,
                    "points": points})
    return out


def control_rows(summary: dict, method: str, controls: list[str]) -> list[tuple]:
    """The rows of `control_differences` as table cells."""
    rows = []
    for c in control_differences(summary, method, controls):
        d, low, high = c["difference"]
        rows.append((c["label"], c["units"], f"{d:+.3f} [{_cell(low)}, {_cell(high)}]",
                     c["how"], "–" if c["points"] is None else f"{c['points'][0]:+.1f}"))
    return rows




def controls_for(grid: Grid, tested: Group, on_it: Sequence[Group]) -> list[Group]:
    """The controls of a tested group among `on_it` (the groups on its dataset), in control
    order: those with a control labeller that train the tested group's learner, and those
    that learn from no reward at all (BC), whatever their learner."""
    def kind(g: Group) -> LabellerKind:
        return grid.labellers[str(g.labeller)].labeller_kind

    return sorted((g for g in on_it if kind(g).control_order is not None
                   and (g.learner == tested.learner or kind(g).imitation)),
                  key=lambda g: kind(g).control_order)  # type: ignore[arg-type,return-value]


def tested_groups(grid: Grid, on_it: Sequence[Group]) -> list[Group]:
    """The groups among `on_it` whose labeller is the one under test (OTR)."""
    return [g for g in on_it if grid.labellers[str(g.labeller)].labeller_kind.under_test]


def regime_controls(grid: Grid) -> list[tuple[str, str, list[str]]]:
    """(dataset, tested group, its controls on that dataset: constant reward, BC, true
    reward, in that order) for every dataset of the grid."""
    out = []
    for dataset in grid.used_datasets():
        on_it = [g for g in grid.groups if g.dataset == dataset]
        out += [(dataset, g.name, [c.name for c in controls_for(grid, g, on_it)])
                for g in tested_groups(grid, on_it)]
    return out


def regime_control_rows(summary: dict, grid: Grid) -> list[tuple]:
    """For every dataset regime: each OTR group minus each control trained on the same
    dataset (constant reward, BC, true reward), as `control_rows`."""
    return [(dataset, *row) for dataset, method, controls in regime_controls(grid)
            for row in control_rows(summary, method, controls)]


def regime_control_differences(summary: dict, grid: Grid) -> list[dict]:
    """The numbers of `regime_control_rows`, each with its dataset."""
    return [{**c, "dataset": dataset} for dataset, method, controls in regime_controls(grid)
            for c in control_differences(summary, method, controls)]


def regime_datasets(grid: Grid, summary: dict) -> list[str]:
    """Datasets whose groups were trained on several dataset replicates (the regimes)."""
    out = []
    for g in grid.groups:
        s = summary["groups"].get(g.name)
        if g.dataset and s is not None and "replicates" in s and g.dataset not in out:
            out.append(g.dataset)
    return out


def regime_cells(summary: dict, grid: Grid) -> dict[str, dict[str, dict]]:
    """{method label: {regime dataset: the group's `final` summary}} of the replicated
    groups, one row per declared method ([methods.<name>] of experiments.toml; a replicated
    group outside the methods is a row of its own), in grid order."""
    datasets = regime_datasets(grid, summary)
    cells: dict[str, dict[str, dict]] = {}
    for g in grid.groups:
        s = summary["groups"].get(g.name)
        if g.dataset not in datasets or s is None or "replicates" not in s:
            continue
        label = grid.methods[g.method].label if g.method is not None else g.label
        cells.setdefault(label, {})[g.dataset] = s["final"]  # type: ignore[index]
    return cells


def regime_rows(summary: dict, grid: Grid) -> tuple[list[str], list[tuple]]:
    """(header, rows) of the method × regime table: the method, its learner, then the final
    normalised return, mean [95 % t CI over dataset seeds], one column per regime."""
    datasets = regime_datasets(grid, summary)
    learner_of = {(grid.methods[g.method].label if g.method is not None else g.label): g.learner
                  for g in grid.groups}
    rows = []
    for label, by in regime_cells(summary, grid).items():
        row = [label, learner_of[label]]
        for d in datasets:
            f = by.get(d)
            row.append("–" if f is None else f"{f['mean']:.3f} [{_cell(f['mean_ci_low'])}, "
                                             f"{_cell(f['mean_ci_high'])}]")
        rows.append(tuple(row))
    return ["method", "learner", *datasets], rows


DATASET_HEADER = ["dataset", "part", "episodes", "mean", "median", "10–90 %",
                  "≥ 0.9 × expert mean", "full length"]


def dataset_rows(summary: dict) -> list[tuple]:
    """Return distribution of every dataset replicate's parts (normalised returns)."""
    rows = []
    for name, parts in summary["datasets"].items():
        expert = float(np.mean(parts["experts"])) if "experts" in parts else None
        for part, values in parts.items():
            x = np.asarray(values, dtype=np.float64)
            good = "–" if expert is None else f"{np.mean(x >= 0.9 * expert):.2f}"
            lengths = summary.get("dataset_lengths", {}).get(name, {}).get(part)
            full = "–" if lengths is None else f"{np.mean(np.asarray(lengths) >= 500):.2f}"
            rows.append((name, part, str(x.size), f"{x.mean():.3f}", f"{np.median(x):.3f}",
                         f"{np.percentile(x, 10):.3f}–{np.percentile(x, 90):.3f}", good, full))
    return rows
