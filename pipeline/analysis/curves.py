"""Learning curves past a profile's budget: where each group peaks, and what stopping at the
shorter profile's budget costs.

`python -m pipeline.analysis.curves --profile extended` reads results/<profile>/summary.json and,
for the profile named by its `curves_against` row (the standard profile), that profile's
budgets and its stored summary (results/stored/<against>/summary.json). It writes
results/<profile>/tables/curves.{md,tex,json} and results/<profile>/figures/curves.{png,pdf}.

Each curve's units are those of the group's final score (pipeline.analysis.aggregate.final_units):
dataset replicates where a group has several (each replicate's mean over its training seeds),
else training seeds. A change along a curve (the last evaluation minus the one at the shorter
budget) is paired over those units, with a t interval; fewer than two units, or an interval
that holds 0, reads "no change shown".
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np

from infra.atomic import check_texts, json_text, save_text
from infra.cli import InputError, OneLineParser, entry_point
from infra.paths import results_dir, stored_dir
from pipeline.analysis.stats import t_interval
from pipeline.analysis.summary_schema import read_summary
from pipeline.analysis.tables import controls_for, tested_groups
from pipeline.grid.experiments import Grid, GridError, budget, load_grid
from pipeline.grid.kinds import learner_kind
from pipeline.grid.profiles import load_profile

TABLE_HEADER = ["method", "units", "budget (std.)", "at std. budget", "peak (step)", "last",
                "last − at std. budget", "along the curve", "std. profile final"]


@dataclasses.dataclass(frozen=True)
class CurveRow:
    """One group's curve read against the shorter profile's budget (normalised returns)."""

    group: str
    label: str
    kind: str  # offline (gradient steps) or online (environment steps)
    units: str  # what a curve's independent units are
    n: int
    short_steps: int  # the shorter profile's budget for this group
    read_at: int  # the evaluation read as "at the shorter budget": that step or the next one
    last_step: int
    at_short: tuple[float, float, float]  # mean, CI low, CI high
    peak: tuple[float, int]  # the mean curve's maximum and its step
    last: tuple[float, float, float]
    change: tuple[float, float, float]  # last - at_short, paired over units
    verdict: str
    short_final: tuple[float, float, float] | None  # the shorter profile's stored final


def unit_curves(group: dict) -> tuple[np.ndarray, str]:
    """[unit, step] normalised returns of a group summary: each dataset replicate's mean over
    its training seeds where the group has several replicates, else each training seed."""
    curves = np.asarray(group["curve_per_seed"], dtype=np.float64)
    if "replicates" not in group:
        return curves, "training seeds"
    reps = np.asarray(group["replicates"])
    return np.stack([curves[reps == r].mean(0) for r in sorted(set(group["replicates"]))]), \
        "dataset seeds"


def _mean_ci(values: np.ndarray) -> tuple[float, float, float]:
    low, high = t_interval(values)
    return float(np.mean(values)), low, high


def verdict(change: tuple[float, float, float]) -> str:
    """What a paired change along the curve shows: a rise, a decline, or nothing."""
    _, low, high = change
    if math.isnan(low) or low <= 0.0 <= high:
        return "no change shown"
    return "rises" if low > 0.0 else "declines"


def curve_row(name: str, label: str, kind: str, group: dict, short_steps: int,
              short_final: dict | None) -> CurveRow:
    """Read one group's curve at `short_steps`, or at its first evaluation after it where the
    longer profile does not evaluate at that step (an evaluation cadence coarser than the
    shorter budget)."""
    steps = list(group["curve"]["steps"])
    later = [s for s in steps if s >= short_steps]
    if not later or later[0] >= steps[-1]:
        raise InputError(f"group {name}: its curve ends at {steps[-1]}, with no evaluation "
                         f"at or after the shorter budget {short_steps} before its last")
    read_at = later[0]
    curves, units = unit_curves(group)
    j = steps.index(read_at)
    mean_curve = curves.mean(0)
    change = _mean_ci(curves[:, -1] - curves[:, j])
    final = None
    if short_final is not None:
        f = short_final["final"]
        final = (f["mean"], math.nan if f["mean_ci_low"] is None else f["mean_ci_low"],
                 math.nan if f["mean_ci_high"] is None else f["mean_ci_high"])
    return CurveRow(name, label, kind, units, curves.shape[0], short_steps, read_at, steps[-1],
                    _mean_ci(curves[:, j]), (float(mean_curve.max()),
                                             int(steps[int(mean_curve.argmax())])),
                    _mean_ci(curves[:, -1]), change, verdict(change), final)


def curve_rows(summary: dict, short_profile: dict, short_summary: dict | None,
               grid: Grid | None = None) -> list[CurveRow]:
    """One row per trained group of `summary` (reference policies have no curve), in the
    grid's order, read against `short_profile`'s budget of the same name."""
    grid = grid or load_grid()
    rows = []
    for g in grid.groups:
        s = summary["groups"].get(g.name)
        if s is None or not g.learner_kind.trains:
            continue
        try:
            steps = budget(short_profile, g.budget).steps
        except GridError as error:
            raise InputError(str(error)) from None
        other = None if short_summary is None else short_summary["groups"].get(g.name)
        rows.append(curve_row(g.name, g.label, g.kind, s, int(steps), other))
    if not rows:
        raise InputError("the summary holds no trained group with a learning curve")
    return rows


DIFFERENCE_HEADER = ["dataset", "difference", "units", "at std. budget", "last"]


def difference_rows(summary: dict, rows: list[CurveRow], grid: Grid) -> list[dict]:
    """Each OTR group minus each control trained on the same dataset (constant reward, BC,
    true reward), at the shorter budget and at the last evaluation, paired over the shared
    units (dataset replicates)."""
    by_name = {r.group: r for r in rows}
    out = []
    for dataset in dict.fromkeys(g.dataset for g in grid.groups if g.name in by_name
                                 and g.dataset):
        on_it = [g for g in grid.groups if g.dataset == dataset and g.name in by_name]
        for a in tested_groups(grid, on_it):
            controls = controls_for(grid, a, on_it)
            ua, what = unit_curves(summary["groups"][a.name])
            j = list(summary["groups"][a.name]["curve"]["steps"]).index(by_name[a.name].read_at)
            for b in controls:
                ub, _ = unit_curves(summary["groups"][b.name])
                sa, sb = summary["groups"][a.name], summary["groups"][b.name]
                if (ub.shape != ua.shape or sa["curve"]["steps"] != sb["curve"]["steps"]
                        or sa.get("replicates") != sb.get("replicates")):
                    continue  # not the same units and evaluations: not paired
                d = ua - ub
                out.append({"dataset": dataset, "a": a.name, "b": b.name,
                            "label": f"{a.label} − {b.label}", "units": f"{d.shape[0]} {what}",
                            "at_short": _mean_ci(d[:, j]), "last": _mean_ci(d[:, -1])})
    return out


def _interval(v: tuple[float, float, float]) -> str:
    mean, low, high = v
    if math.isnan(low):
        return f"{mean:.3f} [n/a]"
    return f"{mean:.3f} [{low:.3f}, {high:.3f}]"


def row_record_value(v: object) -> object:
    """A value as JSON: every bound that does not exist (fewer than two units) is None."""
    if isinstance(v, float):
        return None if math.isnan(v) else v
    if isinstance(v, tuple | list):
        return [row_record_value(x) for x in v]
    return v


def row_record(row: CurveRow) -> dict:
    """A row as JSON (see `row_record_value`)."""
    return {k: row_record_value(v) for k, v in dataclasses.asdict(row).items()}


def table_cells(row: CurveRow) -> list[str]:
    axis = learner_kind(row.kind).step_abbrev
    budget_cell = f"{row.short_steps:,} {axis}"
    if row.read_at != row.short_steps:
        budget_cell += f" (read at {row.read_at:,})"
    return [row.label, f"{row.n} {row.units}", budget_cell,
            _interval(row.at_short), f"{row.peak[0]:.3f} ({row.peak[1]:,})",
            f"{_interval(row.last)} at {row.last_step:,}", _interval(row.change), row.verdict,
            "–" if row.short_final is None else _interval(row.short_final)]


def caption(profile: str, against: str) -> str:
    return (f"Learning curves of profile {profile} read at profile {against}'s budget. "
            "Normalised return, mean [95 % t CI] over the units named per row (dataset seeds: "
            "each dataset replicate's mean over its training seeds). The change from the "
            "shorter budget to the last evaluation is paired over those units; 'no change "
            "shown' means its interval holds 0 (or fewer than two units). Where the longer "
            "profile does not evaluate at the shorter budget, its first evaluation after it "
            "is read instead (named in the budget column). The last column is "
            f"the {against} profile's own final score, from runs whose schedules (IQL's "
            "cosine-decayed actor rate) end at the shorter budget.")


def _draw(rows: list[CurveRow], summary: dict, grid: Grid, profile: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.publish.report import save_figure

    panels: dict[str, list[CurveRow]] = {}
    for row in rows:
        g = grid.group(row.group)
        panels.setdefault(g.dataset or "online", []).append(row)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.3), squeeze=False)
    for ax, (panel, members) in zip(axes[0], panels.items(), strict=True):
        for i, row in enumerate(members):
            s = summary["groups"][row.group]
            curves, _ = unit_curves(s)
            steps = s["curve"]["steps"]
            for unit in curves:
                ax.plot(steps, unit, color=f"C{i}", lw=0.6, alpha=0.45)
            ax.plot(steps, curves.mean(0), color=f"C{i}", lw=1.8, label=row.label)
        ax.axvline(members[0].short_steps, color="k", ls="--", lw=0.8)
        ax.set_title(panel)
        ax.set_xlabel(learner_kind(members[0].kind).step_unit)
        ax.set_ylabel("normalised return")
        ax.legend(fontsize=6, loc="lower right")
    fig.suptitle("Thin lines: units (dataset or training seeds); thick: their mean; dashed: "
                 "the standard budget", fontsize=8)
    save_figure(fig, profile, "curves")
    plt.close(fig)


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.analysis.curves")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--against", help="the shorter profile (default: the profile's "
                        "curves_against row)")
    parser.add_argument("--no-figure", action="store_true", help="write the tables only")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if the "
                        "stored curves.md or curves.json differs from what would be written")
    args = parser.parse_args(argv)
    profile = load_profile(args.profile)
    against = args.against or profile.get("curves_against")
    if not against:
        raise InputError(f"profile {args.profile!r} names no curves_against profile "
                         "(give --against)")
    short = load_profile(against)
    path = results_dir(args.profile) / "summary.json"
    if not path.is_file():
        raise InputError(f"{path} does not exist (run make reproduce PROFILE={args.profile})")
    summary = read_summary(path)
    stored = stored_dir(against) / "summary.json"
    short_summary = read_summary(stored) if stored.is_file() else None
    grid = load_grid().for_profile(profile)
    rows = curve_rows(summary, short, short_summary, grid)
    from pipeline.publish.report import markdown_table, save_table

    tables = results_dir(args.profile) / "tables"
    record = {"profile": args.profile, "against": against,
              "caption": caption(args.profile, against), "rows": [row_record(r) for r in rows]}
    differences = difference_rows(summary, rows, grid)
    record["differences"] = [{**d, "at_short": row_record_value(d["at_short"]),
                              "last": row_record_value(d["last"])} for d in differences]
    diff_cells = [[d["dataset"], d["label"], d["units"], _interval(d["at_short"]),
                   _interval(d["last"])] for d in differences]
    text = "\n".join([*markdown_table(TABLE_HEADER, [table_cells(r) for r in rows]), "",
                      caption(args.profile, against), "",
                      *markdown_table(DIFFERENCE_HEADER, diff_cells), "",
                      "OTR + IQL minus each control trained on the same dataset replicates, at "
                      f"the {against} budget and at the last evaluation (mean [95 % paired t "
                      "CI over the units])."]) + "\n"
    files = {tables / "curves.md": text, tables / "curves.json": json_text(record)}
    if args.check:
        check_texts(files, f"python -m pipeline.analysis.curves --profile {args.profile}")
        print(f"{tables}: curves.md and curves.json match the summary")
        return 0
    if not args.no_figure:
        _draw(rows, summary, grid, args.profile)
    save_table(TABLE_HEADER, [table_cells(r) for r in rows], args.profile, "curves")
    save_table(DIFFERENCE_HEADER, diff_cells, args.profile, "curves_differences")
    for path, content in files.items():  # curves.md: the table with its caption
        save_text(path, content)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
