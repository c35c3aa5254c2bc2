"""`make check`: compare a regenerated summary.json with the stored one, within tolerances.

Tolerances come from results/tolerances.toml. What is compared:

* every group: its seeds, final step, evaluation steps and episodes per evaluation, exactly;
* deterministic groups (reference policies) and the dataset returns: every number, tightly
  (except the bounds of bootstrap and t intervals, derived from per-seed values that are);
* OTR labelling: every number of the stored labelling summary, within the OTR tolerance;
* replay datasets (made by training an online learner, so not repeatable across machines):
  their demonstrations exactly, their unlabeled returns by the mean, within the training
  allowance; their labels only by presence;
* training groups: the final mean, IQM and full-length fraction, and the mean and IQM
  normalised return and mean episode length (over 500) at every evaluation step, each within
  ci_factor x the pooled t-based 95 % half-width of the two runs' means + atol (the final
  length and per-seed finals agree with these by the summary schema's own checks).

Anything stored but absent from the regenerated summary fails, and so does a NaN or infinite
number anywhere in either file. Per-seed values of training groups are not compared one by
one (they are not expected to repeat across machines); their spread enters the allowances.
"""

from __future__ import annotations

import math
import re
import sys
import tomllib
from collections.abc import Sequence

from scipy import stats

from infra.cli import InputError, OneLineParser, UsageError, entry_point
from infra.jsonl import non_finite_fields
from infra.paths import ROOT, results_dir, stored_dir
from pipeline.analysis.claims import EQUIV, UNSURE, claims_of, judge, load_claims, smallest_alpha
from pipeline.analysis.stats import t_interval
from pipeline.analysis.summary_schema import read_summary, validate_summary
from pipeline.grid.experiments import Grid, load_grid
from pipeline.grid.kinds import group_kind

TOLERANCES = ROOT / "results" / "tolerances.toml"
MAX_STEPS = 500
EXACT_FIELDS = ("seeds", "final_step", "episodes_per_evaluation")


def half_width(values: Sequence[float]) -> float:
    """t-based 95 % half-width of the mean of `values` (0 for fewer than two)."""
    low, high = t_interval(values)
    return 0.0 if math.isnan(low) else (high - low) / 2


class Comparison:
    """Failures collected while comparing a regenerated summary with the stored one."""

    def __init__(self) -> None:
        self.failures: list[str] = []
        self.compared = 0

    def close(self, name: str, a: float, b: float, rtol: float, atol: float) -> None:
        self.compared += 1
        if not (math.isfinite(a) and math.isfinite(b)):
            self.failures.append(f"{name}: non-finite value (got {a}, stored {b})")
        elif not math.isclose(a, b, rel_tol=rtol, abs_tol=atol):
            self.failures.append(f"{name}: got {a:.6g}, stored {b:.6g} (rtol {rtol}, atol {atol})")

    def within(self, name: str, a: float, b: float, allowed: float) -> None:
        self.compared += 1
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(allowed)):
            self.failures.append(f"{name}: non-finite value (got {a}, stored {b})")
        elif abs(a - b) > allowed:
            self.failures.append(f"{name}: got {a:.4f}, stored {b:.4f}, |diff| {abs(a - b):.4f}"
                                 f" > allowed {allowed:.4f}")

    def same_numbers(self, name: str, ours: object, stored: object, rtol: float,
                     atol: float) -> None:
        """Every number of `stored` must be in `ours` at the same place, within tolerance;
        a stored key or list entry that `ours` lacks fails once, named by its path."""
        if isinstance(stored, dict):
            if not isinstance(ours, dict):
                self.failures.append(f"{name}: missing from the regenerated results")
                return
            for key in stored:
                if key not in ours:
                    self.failures.append(f"{name}.{key}: missing from the regenerated results")
                else:
                    self.same_numbers(f"{name}.{key}", ours[key], stored[key], rtol, atol)
            extra = sorted(set(ours) - set(stored))
            if extra:
                self.failures.append(f"{name}: not in the stored results: {', '.join(extra[:3])}")
        elif isinstance(stored, list):
            if not isinstance(ours, list) or len(ours) != len(stored):
                self.failures.append(f"{name}: {len(stored)} stored entries, got "
                                     f"{len(ours) if isinstance(ours, list) else 'none'}")
                return
            for i, (x, y) in enumerate(zip(ours, stored, strict=True)):
                self.same_numbers(f"{name}[{i}]", x, y, rtol, atol)
        elif isinstance(stored, int | float) and not isinstance(stored, bool):
            if isinstance(ours, bool) or not isinstance(ours, int | float):
                self.failures.append(f"{name}: missing from the regenerated results")
            else:
                self.close(name, float(ours), float(stored), rtol, atol)
        elif ours != stored:
            self.failures.append(f"{name}: got {ours!r}, stored {stored!r}")


def _pooled(*half_widths: float) -> float:
    return math.sqrt(sum(h * h for h in half_widths))


def compare_training(c: Comparison, name: str, a: dict, b: dict, train: dict) -> None:
    """Statistical comparison of one trained group (see the module docstring). The allowance
    of each statistic is ci_factor x the pooled t half-width of the two runs' means + atol."""
    factor, atol = train["ci_factor"], train["atol"]
    finals_a = [row[-1] for row in a["curve_per_seed"]]
    finals_b = [row[-1] for row in b["curve_per_seed"]]
    final_hw = _pooled(half_width(finals_a), half_width(finals_b))
    c.within(f"{name} final mean", a["final"]["mean"], b["final"]["mean"],
             factor * final_hw + atol)
    c.within(f"{name} final IQM", a["final"]["iqm"], b["final"]["iqm"], factor * final_hw + atol)
    full_hw = _pooled(half_width(a["final_full_length_per_seed"]),
                      half_width(b["final_full_length_per_seed"]))
    c.within(f"{name} final full-length fraction", a["final_full_length"],
             b["final_full_length"], factor * full_hw + atol)
    n_a, n_b = len(a["curve_per_seed"]), len(b["curve_per_seed"])

    def length_hw(group: dict, n: int, j: int) -> float:
        std = group["curve"]["length_std"][j] / MAX_STEPS
        return float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n) if n > 1 else 0.0

    for j, step in enumerate(b["curve"]["steps"]):
        hw = _pooled(half_width([row[j] for row in a["curve_per_seed"]]),
                     half_width([row[j] for row in b["curve_per_seed"]]))
        c.within(f"{name} mean at step {step}", a["curve"]["mean"][j], b["curve"]["mean"][j],
                 factor * hw + atol)
        c.within(f"{name} IQM at step {step}", a["curve"]["iqm"][j], b["curve"]["iqm"][j],
                 factor * hw + atol)
        hw = _pooled(length_hw(a, n_a, j), length_hw(b, n_b, j))
        c.within(f"{name} mean length / {MAX_STEPS} at step {step}",
                 a["curve"]["length_mean"][j] / MAX_STEPS,
                 b["curve"]["length_mean"][j] / MAX_STEPS, factor * hw + atol)


INTERVAL_FIELDS = ("mean_ci_low", "mean_ci_high", "iqm_ci_low", "iqm_ci_high")


def _without_intervals(group: dict) -> dict:
    """A reference group's summary without its label, folder and derived interval bounds
    (a bootstrap bound moves in its 5th digit when a per-seed value moves in its 15th; the
    per-seed values it derives from are compared)."""
    out = {k: v for k, v in group.items() if k not in ("label", "dir")}
    out["final"] = {k: v for k, v in group["final"].items() if k not in INTERVAL_FIELDS}
    return out


REPLICATE_SUFFIX = re.compile(r"-r\d+$")


def trained_datasets(names: Sequence[str], grid: Grid) -> set[str]:
    """The dataset replicates among `names` whose unlabeled part an online learner's training
    made (`source = "replay"`): like a trained group, they need not repeat across machines."""
    return {n for n in names if (d := grid.datasets.get(REPLICATE_SUFFIX.sub("", n)))
            is not None and not d.collected}


def compare_trained_dataset(c: Comparison, name: str, a: dict, b: dict, det: dict,
                            train: dict) -> None:
    """A replay dataset: its demonstrations exactly (the scripted expert made them), its
    unlabeled returns by their mean, within the training allowance."""
    if "experts" in b:
        c.same_numbers(f"datasets.{name}.experts", a.get("experts"), b["experts"], det["rtol"],
                       det["atol"])
    if "unlabeled" in b:
        if not a.get("unlabeled"):
            c.failures.append(f"datasets.{name}.unlabeled: missing from the regenerated results")
            return
        hw = _pooled(half_width(a["unlabeled"]), half_width(b["unlabeled"]))
        c.within(f"datasets.{name} unlabeled mean return", sum(a["unlabeled"]) / len(
            a["unlabeled"]), sum(b["unlabeled"]) / len(b["unlabeled"]),
            train["ci_factor"] * hw + train["atol"])


def compare(ours: dict, stored: dict, tolerances: dict,
            trained: set[str] | frozenset[str] = frozenset()) -> list[str]:
    """Human-readable failures; empty when everything is within tolerance. `trained` names
    the dataset replicates made by training (trained_datasets): their labels are not
    compared number by number and their unlabeled returns only by their mean."""
    c = Comparison()
    for label, summary in (("regenerated", ours), ("stored", stored)):
        bad = non_finite_fields(summary)
        if bad:
            c.failures.append(f"{label} summary has non-finite values at {', '.join(bad[:3])}")
    for section in ("groups", "labelling", "datasets"):
        if section not in stored:
            c.failures.append(f"stored summary lacks the section {section!r}")
        if section not in ours:
            c.failures.append(f"regenerated summary lacks the section {section!r}")
    if c.failures:
        return c.failures
    det, otr, train = tolerances["deterministic"], tolerances["otr"], tolerances["training"]
    for name in sorted(set(stored["groups"]) | set(ours["groups"])):
        if name not in ours["groups"]:
            c.failures.append(f"{name}: missing from the regenerated results")
            continue
        if name not in stored["groups"]:
            c.failures.append(f"{name}: not in the stored results")
            continue
        a, b = ours["groups"][name], stored["groups"][name]
        differ = [k for k in EXACT_FIELDS if a.get(k) != b.get(k)]
        if a["curve"]["steps"] != b["curve"]["steps"]:
            differ.append("evaluation steps")
        if differ:
            c.failures.append(f"{name}: {', '.join(differ)} differ from the stored run")
            continue
        if not group_kind(b).trains:  # deterministic evaluations
            c.same_numbers(name, _without_intervals(a), _without_intervals(b), det["rtol"],
                           det["atol"])
        else:
            compare_training(c, name, a, b, train)
    def exact(section: dict) -> dict:
        return {k: v for k, v in section.items() if k.split("/", 1)[0] not in trained}

    c.same_numbers("labelling", exact(ours["labelling"]), exact(stored["labelling"]),
                   otr["rtol"], otr["atol"])
    for key in sorted(set(stored["labelling"]) - set(exact(stored["labelling"]))):
        if key not in ours["labelling"]:
            c.failures.append(f"labelling.{key}: missing from the regenerated results")
    for key, b in exact(stored["labelling"]).items():
        a = ours["labelling"].get(key, {})
        if "expert_wins" in b and a.get("expert_wins") != b["expert_wins"]:
            c.failures.append(f"labelling {key}: winning experts differ")
    c.same_numbers("datasets", exact(ours["datasets"]), exact(stored["datasets"]),
                   det["rtol"], det["atol"])
    c.same_numbers("dataset_lengths", exact(ours.get("dataset_lengths", {})),
                   exact(stored.get("dataset_lengths", {})), 0.0, 0.0)
    for name in sorted(set(stored["datasets"]) - set(exact(stored["datasets"]))):
        if name not in ours["datasets"]:
            c.failures.append(f"datasets.{name}: missing from the regenerated results")
        else:
            compare_trained_dataset(c, name, ours["datasets"][name], stored["datasets"][name],
                                    det, train)
    if not c.compared and not c.failures:
        c.failures.append("nothing was compared: the stored summary holds no results")
    return c.failures


def compare_same_runs(ours: dict, other: dict, tolerances: dict, atol: float) -> list[str]:
    """Failures of a summary against another made from the same runs by another route (the
    Ray launcher with seed chunks vs make): everything identical, except that an offline
    group's per-seed returns may differ by `atol` and its statistics by the training
    tolerance, because a seed vmapped among fewer seeds gets other float rounding."""
    c = Comparison()
    bad = non_finite_fields(ours) + non_finite_fields(other)
    if bad:
        return [f"non-finite values at {', '.join(bad[:3])}"]
    offline = {n for n, g in other.get("groups", {}).items()
               if group_kind(g).vectorised_seeds}
    strip = {**ours, "groups": {n: g for n, g in ours.get("groups", {}).items()
                                if n not in offline}}
    c.same_numbers("summary", strip, {**other, "groups": {
        n: g for n, g in other.get("groups", {}).items() if n not in offline}}, 0.0, 0.0)
    for name in sorted(offline):
        a, b = ours["groups"].get(name), other["groups"][name]
        if a is None:
            c.failures.append(f"{name}: missing")
            continue
        c.same_numbers(name, {k: a.get(k) for k in (*EXACT_FIELDS, "kind", "learner")},
                       {k: b.get(k) for k in (*EXACT_FIELDS, "kind", "learner")}, 0.0, 0.0)
        c.same_numbers(f"{name}.curve_per_seed", a["curve_per_seed"], b["curve_per_seed"],
                       0.0, atol)
        compare_training(c, name, a, b, tolerances["training"])
    return c.failures


def only_groups(summary: dict, names: Sequence[str], where: object) -> dict:
    """`summary` with only the groups `names` (each must be there) and no `missing` list."""
    groups = summary.get("groups", {})
    absent = [n for n in names if n not in groups]
    if absent or not names:
        raise InputError(f"{where}: no group {', '.join(absent)}" if absent
                         else "--groups names no group")
    kept = {k: v for k, v in summary.items() if k != "missing"}
    return {**kept, "groups": {n: groups[n] for n in names}}


FRAGILE_P = 0.01  # a definite verdict whose rule no longer gives it at 99 % sits near its edge


def verdict_failures(ours: dict, stored: dict, profile: str) -> list[str]:
    """Claims whose verdict on the regenerated summary differs from the stored one's. The
    numeric allowances of a trained group (a CI and 0.01) are wider than some effects a
    verdict rests on, so the verdicts are compared as well. Excused, and named: a change
    between "inconclusive" and a definite verdict that its rule no longer gives at 99 %
    (smallest alpha above FRAGILE_P) in either summary, which a run-to-run difference
    within the allowances can tip (an equivalence counts as such a neighbour, of either). A
    change between "holds" and "does not hold" always fails."""
    claims, settings = load_claims()
    out = []
    for claim in claims_of(claims, profile):
        a = judge(claim, ours.get("groups", {}), settings)["verdict"]
        b = judge(claim, stored.get("groups", {}), settings)["verdict"]
        if a == b:
            continue
        # next to each other: one side inconclusive or an equivalence (not holds against
        # does not hold), and each side that is not inconclusive near its edge
        decided = [(v, g) for v, g in ((a, ours), (b, stored)) if v != UNSURE]
        fragile = {a, b} & {UNSURE, EQUIV} != set() and all(
            smallest_alpha(claim, g["groups"], settings, v) > FRAGILE_P for v, g in decided)
        if fragile:
            print(f"note: {claim['id']}: {b!r} stored, {a!r} now; excused (its definite "
                  f"verdict does not stand at 99 %)")
        else:
            out.append(f"claim {claim['id']}: verdict {a!r}, stored {b!r}")
    return out


def max_offline_difference(ours: dict, other: dict) -> tuple[float, str]:
    """The largest |difference| of a per-seed mean normalised return of an offline group, and
    where it is."""
    worst, where = 0.0, "-"
    for name, b in other["groups"].items():
        a = ours["groups"].get(name)
        if not group_kind(b).vectorised_seeds or a is None:
            continue
        for i, (row_a, row_b) in enumerate(zip(a["curve_per_seed"], b["curve_per_seed"],
                                               strict=False)):
            for j, (x, y) in enumerate(zip(row_a, row_b, strict=False)):
                if abs(x - y) > worst:
                    worst = abs(x - y)
                    where = f"{name} seed {b['seeds'][i]} step {b['curve']['steps'][j]}"
    return worst, where


def load_tolerances() -> dict:
    try:
        with TOLERANCES.open("rb") as handle:
            tolerances = tomllib.load(handle)
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise InputError(f"{TOLERANCES}: {error}") from None
    for section, keys in (("deterministic", ("rtol", "atol")), ("otr", ("rtol", "atol")),
                          ("training", ("ci_factor", "atol"))):
        for key in keys:
            value = tolerances.get(section, {}).get(key)
            if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise InputError(f"{TOLERANCES}: [{section}] {key} must be a number >= 0")
    return tolerances


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.analysis.check")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--summary", help="summary to check (default: regenerated from the "
                                          "profile's run folders, in memory)")
    parser.add_argument("--against", help="another summary of the same runs (e.g. make's, "
                                          "beside the launcher's): identical, offline groups "
                                          "within --atol and the training tolerance")
    parser.add_argument("--groups", help="with --against: compare only these groups "
                                         "(comma-separated), the datasets and the labels")
    parser.add_argument("--atol", type=float, default=0.0,
                        help="with --against: allowed |difference| of an offline group's "
                             "per-seed returns (default 0)")
    args = parser.parse_args(argv)
    ours_path = args.summary or results_dir(args.profile) / "runs"
    stored_path = args.against or stored_dir(args.profile) / "summary.json"
    if args.groups is not None and not args.against:
        raise UsageError("--groups goes with --against")
    stored = read_summary(stored_path)
    if args.summary:
        ours = read_summary(ours_path)
    else:
        from pipeline.analysis.summary import build_summary

        if not results_dir(args.profile).is_dir():
            raise InputError(f"{results_dir(args.profile)} does not exist (run make reproduce "
                             f"PROFILE={args.profile})")
        ours = validate_summary(build_summary(args.profile)[0], ours_path)
    for label, summary, path in (("regenerated", ours, ours_path), ("stored", stored,
                                                                      stored_path)):
        if not args.against and summary.get("profile") != args.profile:
            raise InputError(f"{path}: the {label} summary is of profile "
                             f"{summary.get('profile')!r}, not {args.profile!r}")
    if args.groups is not None:
        names = [g for g in args.groups.split(",") if g]
        ours, stored = (only_groups(ours, names, ours_path),
                        only_groups(stored, names, stored_path))
    if args.against:
        if not (args.atol >= 0 and math.isfinite(args.atol)):
            raise UsageError("--atol must be a finite number >= 0")
        failures = compare_same_runs(ours, stored, load_tolerances(), args.atol)
        worst, where = max_offline_difference(ours, stored)
        if failures:
            print(f"{ours_path} vs {stored_path}: {len(failures)} difference(s)")
            for line in failures[:20]:
                print(f"  {line}")
            return 1
        print(f"{ours_path} equals {stored_path}: identical except offline groups' per-seed "
              f"returns, largest |difference| {worst:.4f} ({where}; allowed {args.atol})")
        return 0
    names = [*stored.get("datasets", {}), *ours.get("datasets", {})]
    failures = compare(ours, stored, load_tolerances(), trained_datasets(names, load_grid()))
    failures += verdict_failures(ours, stored, args.profile)
    if failures:
        print(f"check {args.profile}: {len(failures)} value(s) outside tolerance")
        for line in failures:
            print(f"  {line}")
        return 1
    print(f"check {args.profile}: every value within the stored tolerances ({stored_path})")
    return 0



if __name__ == "__main__":
    sys.exit(main())
