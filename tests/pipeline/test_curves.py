"""Learning curves read against a shorter profile's budget (pipeline/analysis/curves.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from infra.cli import InputError
from pipeline.analysis import curves
from pipeline.analysis.aggregate import group_summary, load_group
from pipeline.grid.experiments import load_grid

STEPS = (0, 1000, 2000, 3000)


def _group(tmp_path, name, per_unit, replicates=True, steps=STEPS):
    """A group summary from curves per unit: replicate folders d<r>/ with two seeds each
    (seed 1 = seed 0 + 0.01), or seeds only."""
    root = tmp_path / name
    for unit, curve in enumerate(per_unit):
        folder = root / (f"d{unit}" if replicates else f"seeds-{unit}-{unit}")
        folder.mkdir(parents=True)
        seeds = (0, 1) if replicates else (unit,)
        with (folder / "results.jsonl").open("w") as handle:
            for seed in seeds:
                for step, value in zip(steps, curve, strict=True):
                    v = value + 0.01 * seed if replicates else value
                    handle.write(json.dumps({"seed": seed, "step": step, "lengths": [500],
                                             "normalized_returns": [v]}) + "\n")
    return group_summary(load_group(name, root))


def test_units_are_dataset_means_or_seeds(tmp_path):
    g = _group(tmp_path, "a", [(0.1, 0.5, 0.6, 0.7), (0.2, 0.6, 0.7, 0.8)])
    units, what = curves.unit_curves(g)
    assert what == "dataset seeds" and units.shape == (2, 4)
    np.testing.assert_allclose(units[:, -1], [0.705, 0.805])
    g = _group(tmp_path, "b", [(0.1, 0.5, 0.6, 0.7)] * 3, replicates=False)
    assert curves.unit_curves(g)[1] == "training seeds"


def test_a_consistent_decline_is_called_a_decline(tmp_path):
    g = _group(tmp_path, "a", [(0.1, 0.9, 0.85, 0.80), (0.1, 0.92, 0.86, 0.81),
                               (0.1, 0.91, 0.87, 0.79)])
    row = curves.curve_row("a", "A", "offline", g, 1000, None)
    assert row.verdict == "declines" and row.change[2] < 0
    assert row.peak == (pytest.approx(0.915), 1000)
    assert row.n == 3 and row.last_step == 3000


def test_a_rise_and_no_change(tmp_path):
    up = _group(tmp_path, "up", [(0.1, 0.5, 0.6, 0.7), (0.1, 0.52, 0.61, 0.72),
                                 (0.1, 0.49, 0.58, 0.69)])
    assert curves.curve_row("up", "U", "offline", up, 1000, None).verdict == "rises"
    noisy = _group(tmp_path, "noisy", [(0.1, 0.5, 0.6, 0.6), (0.1, 0.5, 0.4, 0.4)])
    assert curves.curve_row("noisy", "N", "offline", noisy, 1000, None).verdict \
        == "no change shown"


def test_one_unit_is_never_a_change(tmp_path):
    g = _group(tmp_path, "one", [(0.1, 0.9, 0.5, 0.2)], replicates=False)
    row = curves.curve_row("one", "O", "offline", g, 1000, None)
    assert row.n == 1 and row.verdict == "no change shown"
    assert curves.row_record(row)["change"][1] is None  # no bound: valid JSON


def test_a_budget_between_evaluations_is_read_at_the_next_one(tmp_path):
    g = _group(tmp_path, "a", [(0.1, 0.5, 0.6, 0.7), (0.1, 0.5, 0.62, 0.7)])
    row = curves.curve_row("a", "A", "offline", g, 1500, None)
    assert row.read_at == 2000 and row.at_short[0] == pytest.approx(0.615)  # seed 1: +0.01
    assert curves.table_cells(row)[2] == "1,500 grad. (read at 2,000)"
    exact = curves.curve_row("a", "A", "offline", g, 2000, None)
    assert exact.read_at == 2000 and curves.table_cells(exact)[2] == "2,000 grad."
    with pytest.raises(InputError, match="no evaluation at or after the shorter budget"):
        curves.curve_row("a", "A", "offline", g, 2500, None)  # only the last one after it
    with pytest.raises(InputError, match="no evaluation at or after the shorter budget"):
        curves.curve_row("a", "A", "offline", g, 3000, None)


def test_rows_follow_the_grid_and_skip_reference_groups(tmp_path):
    grid = load_grid()
    otr = _group(tmp_path, "otr10_low", [(0.1, 0.9, 0.85, 0.8)] * 2)
    zero = _group(tmp_path, "zero", [(0.4, 0.4, 0.4, 0.4)] * 2, replicates=False)
    summary = {"groups": {"zero": zero, "otr10_low": otr}}
    short = {"name": "short", "budgets": {"regime": {"seeds": "0", "steps": 1000}}}
    stored = {"groups": {"otr10_low": {"final": {"mean": 0.9, "mean_ci_low": 0.88,
                                                   "mean_ci_high": 0.92}}}}
    rows = curves.curve_rows(summary, short, stored, grid)
    assert [r.group for r in rows] == ["otr10_low"]
    assert rows[0].short_final == (0.9, 0.88, 0.92)
    cells = curves.table_cells(rows[0])
    assert len(cells) == len(curves.TABLE_HEADER) and cells[2] == "1,000 grad."
    with pytest.raises(InputError, match="no budget 'regime'"):
        curves.curve_rows(summary, {"name": "short", "budgets": {}}, None, grid)
    with pytest.raises(InputError, match="no trained group"):
        curves.curve_rows({"groups": {"zero": zero}}, short, None, grid)


def test_cli_refuses_a_missing_summary(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(curves, "results_dir", lambda profile: tmp_path / profile)
    assert curves.main(["--profile", "extended"]) == 1
    assert "summary.json does not exist" in capsys.readouterr().err
    assert not (tmp_path / "extended" / "tables").exists()
    assert curves.main(["--profile", "nonesuch"]) == 1
    assert "unknown profile" in capsys.readouterr().err


def test_cli_writes_the_table_and_its_json(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(curves, "results_dir", lambda profile: tmp_path / profile)
    monkeypatch.setattr(curves, "stored_dir", lambda profile: tmp_path / "stored" / profile)
    import pipeline.publish.report as report

    monkeypatch.setattr(report, "results_dir", lambda profile: tmp_path / profile)
    g = _group(tmp_path, "otr10_low", [(0.1, 0.7, 0.8, 0.78), (0.1, 0.72, 0.79, 0.77)],
               steps=(0, 5000, 10000, 15000))
    (tmp_path / "extended").mkdir()
    (tmp_path / "extended" / "summary.json").write_text(
        json.dumps({"profile": "extended", "missing": [], "groups": {"otr10_low": {
            "label": "OTR + IQL (10 demos), low data", "dir": "runs/otr10_low",
            "kind": "offline", "learner": "iql", "dataset": "square-low-v1",
            "labeller": "otr10", "task": "square", **g}},
                    "labelling": {}, "datasets": {}, "dataset_lengths": {}}))
    assert curves.main(["--profile", "extended", "--no-figure"]) == 0
    out = json.loads((tmp_path / "extended" / "tables" / "curves.json").read_text())
    assert out["against"] == "standard" and out["rows"][0]["short_steps"] == 10000
    assert out["rows"][0]["short_final"] is None  # no stored standard summary here
    md = (tmp_path / "extended" / "tables" / "curves.md").read_text()
    assert "over the units" in md and "OTR + IQL (10 demos), low data" in md
    assert (tmp_path / "extended" / "tables" / "curves.tex").is_file()
    assert curves.main(["--profile", "extended", "--check"]) == 0
    (tmp_path / "extended" / "tables" / "curves.md").write_text("stale\n")
    assert curves.main(["--profile", "extended", "--check"]) == 1
    assert "out of date: curves.md" in capsys.readouterr().err


def test_differences_pair_otr_with_the_controls_on_its_dataset(tmp_path):
    grid = load_grid().for_profile("extended")
    otr = _group(tmp_path, "otr10_low", [(0.1, 0.8, 0.8, 0.8), (0.1, 0.7, 0.7, 0.7)])
    const = _group(tmp_path, "constant_low", [(0.1, 0.6, 0.7, 0.75), (0.1, 0.5, 0.6, 0.65)])
    other = _group(tmp_path, "constant_mixed", [(0.1, 0.1, 0.1, 0.1)] * 2)
    summary = {"groups": {"otr10_low": otr, "constant_low": const, "constant_mixed": other}}
    short = {"name": "short", "budgets": {"regime": {"seeds": "0", "steps": 1000},
                                          "regime_mixed": {"seeds": "0", "steps": 1000}}}
    rows = curves.curve_rows(summary, short, None, grid)
    diffs = curves.difference_rows(summary, rows, grid)
    assert [(d["a"], d["b"]) for d in diffs] == [("otr10_low", "constant_low")]
    assert diffs[0]["at_short"][0] == pytest.approx(0.2)
    assert diffs[0]["last"][0] == pytest.approx(0.05)
    assert diffs[0]["units"] == "2 dataset seeds"
