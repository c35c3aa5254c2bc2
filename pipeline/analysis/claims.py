"""Compute the verdict of each claim in paper/claims.toml from a profile's summary.json.

Each rule (see the comments of paper/claims.toml) is a pure function of the group summaries;
its estimate comes with a 95 % interval over training seeds and, where the estimate is a
return, a D4RL-style normalised score (0 = zero action, 100 = expert).
"""

from __future__ import annotations

import json
import math
import sys
import tomllib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from infra.atomic import save_json, save_text
from infra.cli import InputError, OneLineParser, entry_point
from infra.paths import ROOT, results_dir
from pipeline.analysis.aggregate import final_units, group_score
from pipeline.analysis.stats import (
    at_confidence,
    binomial_interval,
    difference_ci,
    mann_whitney_p,
    t_interval,
    wilcoxon_p,
)
from pipeline.analysis.summary_schema import read_summary
from pipeline.grid.experiments import Variant, load_grid
from pipeline.grid.kinds import group_kind
from pipeline.grid.rows import profile_list

CLAIMS_FILE = ROOT / "paper" / "claims.toml"
HOLDS, FAILS, UNSURE = "holds", "does not hold", "inconclusive"
APART = "not comparable"  # a paper value on another reward scale than the group's task
EQUIV = "equivalent"  # within a margin both ways: the claimed direction not shown
DEFAULTS = {"plateau_window": 0.2, "plateau_gain": 0.02}


TESTS = ("paired", "welch")  # a claim's `test`; without one, paired where the units match
# the unit values `units` reads from a group's final evaluation, by source
FINAL_EVAL_KEYS = {"final_eval": "per_seed", "full_length": "full_length_per_seed"}


def units(group: dict, claim: dict | None = None, source: str = "curve"
          ) -> tuple[np.ndarray, list[int], str]:
    """A group's independent units (values, ids, what they are) under the claim's statistic:
    the final evaluation's score by default; with `last_evaluations = k`, each run's mean over
    its last k evaluations (a reference policy, evaluated once, gives that evaluation);
    with `source = "final_eval"`, each run's score on its one-off final evaluation. Runs on
    several dataset replicates are averaged per replicate (units: dataset seeds).
    ValueError for a trained group with fewer than k evaluations or without a final
    evaluation."""
    k = (claim or {}).get("last_evaluations")
    if source in FINAL_EVAL_KEYS:
        if "final_eval" not in group:
            raise ValueError("a group without a final evaluation")
        per_run = np.asarray(group["final_eval"][FINAL_EVAL_KEYS[source]], dtype=np.float64)
    elif k is None:
        return final_units(group)
    else:
        curve = np.asarray(group["curve_per_seed"], dtype=np.float64)
        if curve.shape[1] < k and group_kind(group).trains:
            raise ValueError(f"{curve.shape[1]} evaluations, fewer than the rule's last {k}")
        per_run = curve[:, -k:].mean(axis=1)
    if "replicates" in group:
        reps = np.asarray(group["replicates"])
        ids = sorted(set(group["replicates"]))
        return np.array([per_run[reps == r].mean() for r in ids]), ids, "dataset seeds"
    return per_run, list(group["seeds"]), "training seeds"


def statistic_name(claim: dict) -> str:
    """What a claim's unit value is, in words."""
    k = claim.get("last_evaluations")
    return "final evaluation" if k is None else f"mean of the last {k} evaluations"


def _diff(groups: dict, a: str, b: str, claim: dict | None = None, source: str = "curve"
          ) -> tuple[float, float, float, str]:
    """a − b over the groups' independent units (dataset seeds for replicated groups) under
    the claim's statistic and `test` (paired: ValueError unless both groups have the same
    units; welch: never paired; none: paired where the units match); ValueError if one
    group's units are datasets and the other's training seeds, or the tasks differ."""
    task_a, task_b = groups[a].get("task"), groups[b].get("task")
    if task_a != task_b:
        raise ValueError(f"{a} (task {task_a}) and {b} (task {task_b}) are not on one scale")
    (xa, ia, over_a), (xb, ib, over_b) = (units(groups[a], claim, source),
                                          units(groups[b], claim, source))
    if over_a != over_b:
        raise ValueError(f"{a} ({over_a}) and {b} ({over_b}) are not on one scale")
    test = (claim or {}).get("test")
    if test == "paired" and ia != ib:
        raise ValueError(f"{a} and {b} do not share their units: no paired test")
    if test == "welch":
        ia = ib = None
    d, low, high, method = difference_ci(xa, xb, ia, ib)
    return d, low, high, f"{method} over {over_a}"


def rank_note(groups: dict, a: str, b: str, claim: dict) -> str:
    """The exact rank test beside a claim's t interval: Wilcoxon's signed-rank test on
    paired units, Mann-Whitney's U otherwise (two-sided p)."""
    (xa, ia, _), (xb, ib, _) = units(groups[a], claim), units(groups[b], claim)
    paired = claim.get("test") == "paired" or (claim.get("test") is None and ia == ib)
    name, p = ("Wilcoxon signed-rank", wilcoxon_p(xa - xb)) if paired and ia == ib else (
        "Mann-Whitney U", mann_whitney_p(xa, xb))
    return f"exact {name} p = {p:.4f}" if math.isfinite(p) else f"no {name} test (too few units)"


def final_eval_note(groups: dict, a: str, b: str, claim: dict) -> str | None:
    """The same difference on the one-off final evaluations, reported beside (None where a
    group has none)."""
    if "final_eval" not in groups[a] or "final_eval" not in groups[b]:
        return None
    d, low, high, method = _diff(groups, a, b, claim, source="final_eval")
    episodes = groups[a]["final_eval"]["episodes"]
    return (f"final evaluation ({episodes} episodes per run): {d:+.3f} [{low:+.3f}, "
            f"{high:+.3f}] ({method})")


def _score(groups: dict, value: float, difference: bool = False, *, of: str) -> float | None:
    """The normalised score of a return (or a difference) on the task of group `of`."""
    return group_score(groups, value, difference, task=groups[of].get("task"))


def _verdict(inside: bool, outside: bool, low: float, high: float) -> str:
    if math.isnan(low) or math.isnan(high):
        return UNSURE
    return HOLDS if inside else FAILS if outside else UNSURE


def _interval(name: str, group: dict, claim: dict | None = None) -> str:
    _, ids, over = units(group, claim)
    what = "" if not (claim or {}).get("last_evaluations") else f", {statistic_name(claim)}"
    return f"t over {len(ids)} {over} of {name}{what}"


def full_length_count(group: dict) -> tuple[int, int]:
    """(episodes that ran the full 500 steps, episodes) at the final evaluation, over every
    seed (and dataset replicate) of `group`."""
    fractions = np.asarray(group["final_full_length_per_seed"], dtype=np.float64)
    episodes = int(group.get("episodes_per_evaluation", 0))
    return int(round(float(fractions.sum()) * episodes)), episodes * fractions.size


def rule_survives(claim: dict, groups: dict, _: dict) -> dict:
    g = groups[claim["group"]]
    full, episodes = full_length_count(g)
    if episodes == 0:
        raise ValueError(f"{claim['group']} records no episodes per evaluation")
    low, high = binomial_interval(full, episodes)
    notes = [f"estimate: final full-length fraction ({full}/{episodes} episodes; "
             "Clopper-Pearson over episodes)"]
    above, below = True, False
    for control in claim["controls"]:
        d, dl, dh, method = _diff(groups, claim["group"], control, claim)
        notes.append(f"return − {control}: {d:+.3f} [{dl:+.3f}, {dh:+.3f}] ({method})")
        above &= dl > 0
        below |= dh < 0
    inside = low >= claim["threshold"] and above
    outside = high < claim["threshold"] or below
    return {"ours": full / episodes, "ci_low": low, "ci_high": high,
            "verdict": _verdict(inside, outside, low, high), "note": "; ".join(notes),
            "interval": f"Clopper-Pearson over {episodes} final episodes of {claim['group']}",
            "score": _score(groups, g["final"]["mean"], of=claim["group"])}


def rule_outlasts(claim: dict, groups: dict, _: dict) -> dict:
    """The group's full-length fraction on its final evaluation (per unit) above that of the
    `baseline` group (the zero-action policy: the rate standing still already reaches), by
    Welch t over units, AND its return above every group in `controls`."""
    name, base = claim["group"], claim["baseline"]
    d, low, high, method = _diff(groups, name, base, {**claim, "test": "welch"},
                                 source="full_length")
    fractions = units(groups[name], claim, "full_length")[0]
    rate = units(groups[base], claim, "full_length")[0]
    episodes = groups[name]["final_eval"]["episodes"]
    notes = [f"estimate: full-length fraction on the final evaluation ({episodes} episodes per "
             f"run) minus {base}'s: {fractions.mean():.3f} − {rate.mean():.3f}"]
    above, below = True, False
    for control in claim["controls"]:
        dc, dl, dh, cm = _diff(groups, name, control, claim)
        notes.append(f"return − {control}: {dc:+.3f} [{dl:+.3f}, {dh:+.3f}] ({cm}, "
                     f"{statistic_name(claim)})")
        above &= dl > 0
        below |= dh < 0
    return {"ours": d, "ci_low": low, "ci_high": high,
            "verdict": _verdict(low > 0 and above, high < 0 or below, low, high),
            "note": "; ".join(notes), "interval": method,
            "score": _score(groups, groups[name]["final"]["mean"], of=name)}


def rule_band(claim: dict, groups: dict, _: dict) -> dict:
    g = groups[claim["group"]]
    values = units(g, claim)[0]
    low, high = t_interval(values)
    scale = claim.get("scale_task")
    if scale is not None and g.get("task") != scale:
        return {"ours": float(values.mean()), "ci_low": low, "ci_high": high,
                "verdict": APART, "interval": _interval(claim["group"], g, claim),
                "note": f"the paper's value is on the reward scale of task {scale!r}; "
                        f"{claim['group']} is on task {g.get('task')!r}",
                "score": _score(groups, values.mean(), of=claim["group"])}
    lo_band = claim["paper_value"] - claim["tolerance"]
    hi_band = claim["paper_value"] + claim["tolerance"]
    inside, outside = lo_band <= low and high <= hi_band, high < lo_band or low > hi_band
    return {"ours": float(values.mean()), "ci_low": low, "ci_high": high,
            "verdict": _verdict(inside, outside, low, high),
            "interval": _interval(claim["group"], g, claim),
            "score": _score(groups, values.mean(), of=claim["group"])}


def plateau_gain(group: dict, window: float) -> tuple[float, float, float]:
    """Paired gain of the per-seed curve over the last `window` of the budget, with its CI."""
    steps = np.asarray(group["curve"]["steps"])
    curve = np.asarray(group["curve_per_seed"], dtype=np.float64)
    start = steps[-1] * (1.0 - window)
    j0 = int(np.nonzero(steps <= start)[0][-1]) if np.any(steps <= start) else 0
    gain = curve[:, -1] - curve[:, j0]
    low, high = t_interval(gain)
    return float(gain.mean()), low, high


FLAT, CLIMBING, DECLINING, UNSTABLE = "flat", "climbing", "declining", "unstable"


def plateau_state(low: float, high: float, gain: float) -> str:
    """What the CI [low, high] of a curve's gain over the plateau window shows: flat (inside
    ± gain), climbing (a rise: above 0 and reaching + gain), declining (a fall: below 0 and
    reaching − gain) or unstable (neither shown, e.g. seeds that rise and fall)."""
    if math.isnan(low) or math.isnan(high):
        return UNSTABLE
    if -gain < low and high < gain:
        return FLAT
    if low > 0:
        return CLIMBING
    if high < 0:
        return DECLINING
    return UNSTABLE


def reported_beside(claim: dict, groups: dict, method: str) -> tuple[str, list[str]]:
    """A comparison's interval name with its statistic, and the notes reported beside its
    verdict: the exact rank test (under `last_evaluations`) and the held-out final
    evaluation (where both groups have one)."""
    notes = []
    if claim.get("last_evaluations"):
        method += f", {statistic_name(claim)}"
        notes.append(rank_note(groups, claim["a"], claim["b"], claim))
    held_out = final_eval_note(groups, claim["a"], claim["b"], claim)
    if held_out:
        notes.append(held_out)
    return method, notes


def rule_greater(claim: dict, groups: dict, settings: dict) -> dict:
    d, low, high, method = _diff(groups, claim["a"], claim["b"], claim)
    verdict = _verdict(low > 0, high < 0, low, high)
    method, notes = reported_beside(claim, groups, method)
    if "detectable" in claim:
        notes.append(f"detectable at 80 % power: {claim['detectable']:.3f} (Welch, 10 units a "
                     f"group, the pilot's spreads of {' and '.join(claim.get('pilot', []))})")
    for name in claim.get("plateau", []):
        g = groups[name]
        # More training of a still-climbing group can overturn only the verdict it is
        # behind in: a climbing `a` a "does not hold", a climbing `b` a "holds".
        # (a group that is neither blocks both.)
        blocks = {claim["a"]: FAILS, claim["b"]: HOLDS}.get(name)
        if len(g["curve"]["steps"]) < 2:
            notes.append(f"{name}: one evaluation, no plateau test")
            flat = False
        else:
            gain, gl, gh = plateau_gain(g, settings["plateau_window"])
            # no rise above the plateau gain shown: what more training would not overturn
            flat = not math.isnan(gh) and gh < settings["plateau_gain"]
            state = plateau_state(gl, gh, settings["plateau_gain"])
            notes.append(f"{name} gain over the last {settings['plateau_window']:.0%} of "
                         f"{g['final_step']:,} steps: {gain:+.3f} [{gl:+.3f}, {gh:+.3f}]"
                         f"{'' if state == FLAT else f' ({state})'}")
        if not flat and (blocks is None or verdict == blocks):
            if verdict != UNSURE:
                notes.append(f"{name} not shown to have stopped rising: '{verdict}' could be "
                             "overturned")
            verdict = UNSURE
    return {"ours": d, "ci_low": low, "ci_high": high, "verdict": verdict,
            "note": "; ".join(notes), "interval": method,
            "score": _score(groups, d, difference=True, of=claim["a"])}


def rule_marginal(claim: dict, groups: dict, _: dict) -> dict:
    """d = mean(a) - mean(b) against a margin fixed in advance in score points (`margin`:
    0 = zero action, 100 = expert, on the claim's task). With `direction` (the default) the
    paper's claim is "a slightly better than b": holds if the CI lies in (0, m]; an interval
    inside [-m, m] that holds 0 is reported as "equivalent" (marginal, direction not
    shown). Without it the claim is "within m": holds if the CI lies in [-m, m]. Does not
    hold if the CI lies outside [-m, m] (or, with a direction, entirely below 0). Units,
    statistic and test as the claim says (`last_evaluations`, `test`), with the rank test and
    the held-out final evaluation in the note."""
    d, low, high, method = _diff(groups, claim["a"], claim["b"], claim)
    method, beside = reported_beside(claim, groups, method)
    per_point = _score(groups, 1.0, difference=True, of=claim["a"])
    if per_point is None:
        return {"ours": d, "ci_low": low, "ci_high": high, "verdict": UNSURE,
                "note": "no zero-action and expert references on this task to convert the "
                        "margin", "interval": method, "score": None}
    m = claim["margin"] / per_point  # the margin as a difference of normalised returns
    note = f"margin ± {claim['margin']:g} score points = ± {m:.3f} normalised return (fixed)"
    if claim.get("direction", True):
        inside = 0 < low and high <= m
        outside = high < 0 or low > m or high < -m
        verdict = _verdict(inside, outside, low, high)
        if verdict == UNSURE and -m <= low and high <= m:
            verdict, note = EQUIV, note + "; inside the margin, its sign not shown"
    else:
        verdict = _verdict(-m <= low and high <= m, high < -m or low > m, low, high)
    return {"ours": d, "ci_low": low, "ci_high": high, "verdict": verdict,
            "note": "; ".join([note, *beside]), "interval": method,
            "score": _score(groups, d, difference=True, of=claim["a"])}


def first_reach(group: dict, level: float) -> np.ndarray:
    """Per seed (or dataset replicate): the first evaluation step whose return reaches
    `level`; infinity where no evaluation does."""
    steps = np.asarray(group["curve"]["steps"], dtype=np.float64)
    curve = np.asarray(group["curve_per_seed"], dtype=np.float64)
    out = np.full(curve.shape[0], math.inf)
    for i, row in enumerate(curve):
        hits = np.nonzero(row >= level)[0]
        if hits.size:
            out[i] = steps[hits[0]]
    return out


def rule_early(claim: dict, groups: dict, _: dict) -> dict:
    """The share of the group's seeds whose curve reaches `fraction` of the reference's
    return within `within_steps` steps (gradient steps offline), with a Clopper-Pearson
    interval over seeds: holds above one half, does not hold below it. A seed that has not
    reached the level by the end of a budget shorter than `within_steps` leaves it open."""
    g = groups[claim["group"]]
    if g.get("task") != groups[claim["reference"]].get("task"):
        raise ValueError(f"{claim['group']} and {claim['reference']} are not on one scale "
                         "(different tasks)")
    level = claim["fraction"] * groups[claim["reference"]]["final"]["mean"]
    within = claim["within_steps"]
    reach = first_reach(g, level)
    early = int(np.count_nonzero(reach <= within))
    open_seeds = int(np.count_nonzero(np.isinf(reach))) if g["final_step"] < within else 0
    n = reach.size
    low, high = binomial_interval(early, n)
    lo_all, hi_all = binomial_interval(early + open_seeds, n)  # the open seeds reaching too
    notes = [f"estimate: share of {n} seeds first reaching {level:.3f} (= {claim['fraction']}"
             f" × {claim['reference']}) within {within:,} steps (Clopper-Pearson over seeds)"]
    finite = reach[np.isfinite(reach)]
    if finite.size:
        notes.append(f"first reach: {int(finite.min()):,} to {int(finite.max()):,} steps"
                     + (f"; {n - finite.size} never within {g['final_step']:,}"
                        if finite.size < n else ""))
    if open_seeds:
        notes.append(f"{open_seeds} seeds not there by the {g['final_step']:,}-step budget, "
                     f"shorter than {within:,}: open")
    for online, o in groups.items():
        if group_kind(o).learns_online and o.get("task") == g.get("task"):
            r = first_reach(o, level)
            notes.append(f"{online}: {int(np.count_nonzero(np.isfinite(r)))}/{r.size} seeds "
                         f"reach it within {o['final_step']:,} env steps")
    return {"ours": early / n, "ci_low": low, "ci_high": high,
            "verdict": _verdict(low > 0.5, hi_all < 0.5, low, high),
            "note": "; ".join(notes),
            "interval": f"Clopper-Pearson over {n} training seeds of {claim['group']}",
            "score": None}


RULES: dict[str, tuple[Callable[[dict, dict, dict], dict], tuple[str, ...]]] = {
    "survives": (rule_survives, ("group", "threshold", "controls")),
    "outlasts": (rule_outlasts, ("group", "baseline", "controls")),
    "band": (rule_band, ("group", "paper_value", "tolerance")),
    "greater": (rule_greater, ("a", "b")),
    "marginal": (rule_marginal, ("a", "b", "margin")),
    "early": (rule_early, ("group", "reference", "fraction", "within_steps")),
}


# The keys of a claim that name one group, and those that name a list of them.
GROUP_KEYS = ("group", "a", "b", "scale_low", "scale_high", "reference", "baseline")
GROUP_LIST_KEYS = ("controls", "plateau", "substitutes")


def groups_named(claim: dict) -> list[str]:
    """Every group a claim reads (its substitutes are judged in its subject's place)."""
    names = [claim.get(k) for k in GROUP_KEYS]
    names += claim.get("controls", []) + claim.get("plateau", [])
    return [n for n in dict.fromkeys(names) if n]


def judge(claim: dict, groups: dict, settings: dict | None = None) -> dict:
    """The claim with our estimate, its 95 % CI, a computed verdict and a note; with
    `substitutes`, also the verdict of the same rule with each of those control groups in
    the place of its subject (`subject`: the key holding the claimed method, by default
    `group` or `a`), under `also`: a claim that a control passes too is not about what
    the control lacks."""
    result = _judge(claim, groups, settings)
    result["climbing"] = climbing(claim, groups, {**DEFAULTS, **(settings or {})})
    subject = claim.get("subject", "group" if "group" in claim else "a")
    also = {}
    for name in claim.get("substitutes", []):
        if name in groups:
            twin = {k: v for k, v in claim.items() if k != "substitutes"}
            also[name] = _judge({**twin, subject: name}, groups, settings)["verdict"]
        else:
            also[name] = "no results"
    return {**result, "also": also} if "substitutes" in claim else result


def climbing(claim: dict, groups: dict, settings: dict) -> list[str]:
    """The trained groups a claim reads that have not plateaued by the plateau test, each
    with what its curve shows over the window (`name (climbing|declining|unstable)`): their
    final score may not be their plateau, a flag beside the verdict, which the `plateau`
    lists of the greater rule already act on."""
    out = []
    for name in groups_named(claim):
        g = groups.get(name)
        if g is None or not group_kind(g).trains or len(g["curve"]["steps"]) < 2:
            continue
        _, low, high = plateau_gain(g, settings["plateau_window"])
        state = plateau_state(low, high, settings["plateau_gain"])
        if state != FLAT:
            out.append(f"{name} ({state})")
    return out


def _judge(claim: dict, groups: dict, settings: dict | None = None) -> dict:
    settings = {**DEFAULTS, **(settings or {})}
    if claim["kind"] not in RULES:
        raise ValueError(f"unknown claim kind {claim['kind']!r}")
    missing = [g for g in groups_named(claim) if g not in groups]
    if missing:
        return {**claim, "ours": None, "ci_low": None, "ci_high": None, "verdict": UNSURE,
                "note": f"no results for {missing}", "interval": None, "score": None}
    rule, _ = RULES[claim["kind"]]
    try:
        result = rule(claim, groups, settings)
    except ValueError as error:  # groups on different scales (one dataset vs several)
        return {**claim, "ours": None, "ci_low": None, "ci_high": None, "verdict": UNSURE,
                "note": str(error), "interval": None, "score": None}
    for key in ("ci_low", "ci_high"):
        if result[key] is not None and math.isnan(result[key]):
            result[key] = None
    return {**claim, "note": "", **result}


FAMILY_ALPHA = 0.05  # family-wise error rate of the Holm-Bonferroni marks


def smallest_alpha(claim: dict, groups: dict, settings: dict, verdict: str) -> float:
    """The smallest level alpha at which the claim's rule, every interval at 1 - alpha,
    still gives `verdict` (a p-value of the verdict as a whole; bisection to 1e-4 on the
    log scale). Intervals widen as alpha falls, so a verdict that stands at some alpha
    stands at every larger one."""
    def stands(alpha: float) -> bool:
        with at_confidence(1.0 - alpha):
            return _judge(claim, groups, settings)["verdict"] == verdict

    low, high = 1e-12, 0.05
    if not stands(high):
        return 1.0
    if stands(low):
        return low
    for _ in range(40):
        mid = math.sqrt(low * high)
        low, high = (low, mid) if stands(mid) else (mid, high)
        if high / low < 1.0001:
            break
    return high


def holm(results: list[dict], claims: list[dict], groups: dict, settings: dict) -> list[dict]:
    """Each result with `holm`: whether its verdict (holds or does not hold) survives a
    Holm-Bonferroni correction across all `claims` judged together at family-wise
    FAMILY_ALPHA (None for the other verdicts), and `p`, its smallest alpha."""
    settings = {**DEFAULTS, **settings}
    definite = [i for i, r in enumerate(results) if r["verdict"] in (HOLDS, FAILS)]
    p = {i: smallest_alpha(claims[i], groups, settings, results[i]["verdict"])
         for i in definite}
    m = len(results)
    survives: dict[int, bool] = {}
    going = True
    for rank, i in enumerate(sorted(definite, key=lambda i: p[i])):
        going = going and p[i] <= FAMILY_ALPHA / (m - rank)
        survives[i] = going
    return [{**r, "holm": survives.get(i), "p": p.get(i)} for i, r in enumerate(results)]


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def claims_markdown(results: list[dict], profile: str) -> str:
    lines = [
        f"# Claims of the paper vs this reproduction (profile `{profile}`)",
        "",
        "Ours: the rule's estimate with a 95 % interval: t-based for returns and differences",
        "(paired where two groups share their units, Welch otherwise), Clopper-Pearson over",
        "the final evaluation episodes for a full-length fraction. The units are training",
        "seeds for groups trained on one dataset (no dataset variance in the interval) and",
        "dataset seeds for the regime groups: each replicate is generated independently",
        "and, where the profile's regime budgets set `distinct_seeds`, also trains its own",
        "seed and is evaluated on its own episodes. A still-climbing group (plateau test)",
        "blocks only the verdict that more of its training could overturn, and every verdict",
        "that reads a group the plateau test does not find flat says so (\"not plateaued\").",
        "Margins are fixed score points",
        "(`paper/claims.toml`); \"equivalent\": a difference inside its margin whose claimed",
        "sign is not shown. Each rule holds its claim to 95 %; across the table's claims",
        "(Holm ✓) marks a verdict that also survives a Holm-Bonferroni correction at a",
        "family-wise 5 % (every interval of its rule at the level Holm asks for).",
        "Score: the D4RL-style",
        "normalised score of a return or a difference of returns (0 = zero action, 100 =",
        "expert, both on the claim's task and reward). Claims marked \"Authors' task\" are on",
        "SurRoL's reward scale (the paper's); groups of different tasks are never compared.",
        "Verdicts are computed by `pipeline/analysis/claims.py` from `summary.json` with the",
        "rules in `paper/claims.toml`.",
        "",
        "| claim | paper | ours (95 % CI) | score | verdict | how measured |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        ours = "n/a"
        if r["ours"] is not None:
            ours = f"{r['ours']:.3f} [{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}]"
        how = "; ".join(x for x in (r.get("interval"), r.get("note")) if x)
        passed = [n for n, v in r.get("also", {}).items() if v == HOLDS]
        if passed:
            how = f"also passed by {', '.join(passed)}" + ("; " if how else "") + how
        if r.get("climbing"):
            how = (f"not plateaued: {', '.join(r['climbing'])}" + ("; " if how else "")
                   + how)
        mark = {True: " (Holm ✓)", False: " (not under Holm)"}.get(r.get("holm"), "")
        lines.append(f"| {r['text']} | {r['paper']} | {ours} | {_fmt(r['score'], 1)} | "
                     f"**{r['verdict']}**{mark} | {how} |")
    judged = [r for r in results if r.get("also")]
    if judged:
        lines += ["", "## Which controls pass the same rule", "",
                  "Each claim's rule again, with a control group in the place of the claimed "
                  "method (the same data, task and seeds); a control that passes too shows "
                  "that the claim is about something the control has as well.", "",
                  "| claim | ours | control in its place: verdict |", "|---|---|---|"]
        for r in judged:
            cells = ", ".join(f"{n}: {v}" for n, v in r["also"].items())
            lines.append(f"| {r['text']} | {r['verdict']} | {cells} |")
    return "\n".join(lines) + "\n"


def load_claims(path: Path = CLAIMS_FILE) -> tuple[list[dict], dict]:
    """The claims of paper/claims.toml and its settings; InputError naming a bad entry."""
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
        claims = data["claim"]
    except (OSError, KeyError, tomllib.TOMLDecodeError) as error:
        raise InputError(f"{path}: cannot read the claims ({error})") from None
    grid = load_grid()
    by_id = {c.get("id"): c for c in claims if "of" not in c}
    try:
        claims = [c if "of" not in c else variant_claim(c, by_id, grid.variants)
                  for c in claims]
    except ValueError as error:
        raise InputError(f"{path}: {error}") from None
    for c in claims:
        if c.get("kind") not in RULES:
            raise InputError(f"{path}: claim {c.get('id', '?')!r} has unknown kind "
                             f"{c.get('kind')!r}")
        missing = [k for k in ("id", "text", "paper", *RULES[c["kind"]][1]) if k not in c]
        if missing:
            raise InputError(f"{path}: claim {c.get('id', '?')!r} lacks {missing}")
        if c.get("test") is not None and c["test"] not in TESTS:
            raise InputError(f"{path}: claim {c['id']!r}: test must be one of "
                             f"{', '.join(TESTS)}, got {c['test']!r}")
        bad = [key for key in ("detectable",) if key in c and (
            isinstance(c[key], bool) or not isinstance(c[key], int | float) or not c[key] > 0)]
        if bad:
            raise InputError(f"{path}: claim {c['id']!r}: {bad[0]} must be a positive number")
        k = c.get("last_evaluations")
        if k is not None and (isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 100):
            raise InputError(f"{path}: claim {c['id']!r}: last_evaluations must be an integer "
                             f"in [1, 100], got {k!r}")
        profile_list(c.get("profiles"), f"{path}: claim {c['id']!r}", InputError)
    settings = {k: data.get(k, v) for k, v in DEFAULTS.items()}
    declared = grid.regimes
    out = []
    for c in claims:
        try:
            out += expand_regimes(c, declared)
        except ValueError as error:
            raise InputError(f"{path}: claim {c['id']!r}: {error}") from None
    return out, settings


def claims_of(claims: list[dict], profile: str) -> list[dict]:
    """The claims that judge `profile`: those naming it in `profiles` if any claim does,
    otherwise those that name no profile."""
    own = [c for c in claims if profile in c.get("profiles", ())]
    return own or [c for c in claims if "profiles" not in c]


def variant_claim(claim: dict, by_id: Mapping[str, dict], variants: Mapping[str, Variant]
                  ) -> dict:
    """A claim `of = "<id>"`, `variant = "<name>"` (a [[variants]] row of experiments.toml):
    the claim <id> again on the variant's groups, as `<id>_<variant>`, every group it names
    replaced by that group's on the variant's task, its text prefixed "<Variant label>: ",
    and `scale_task` dropped where it is the variant's own task; any other key it sets
    replaces the inherited one. ValueError naming what does not fit."""
    base_id, name = claim["of"], claim.get("variant")
    if base_id not in by_id:
        raise ValueError(f"claim of {base_id!r}: no such claim")
    if name not in variants:
        raise ValueError(f"claim of {base_id!r}: variant must name a [[variants]] row of "
                         f"experiments.toml ({', '.join(variants) or 'none'}), got {name!r}")
    variant, base = variants[name], by_id[base_id]
    if "regimes" in base:
        raise ValueError(f"claim of {base_id!r}: a regime claim has no variant")

    def moved(group: str) -> str:
        if group not in variant.groups:
            raise ValueError(f"claim of {base_id!r}: group {group!r} has no group on variant "
                             f"{name!r}")
        return variant.groups[group]

    out = {k: v for k, v in base.items() if not (k == "scale_task" and v == variant.task)}
    for key in GROUP_KEYS:
        if key in out:
            out[key] = moved(out[key])
    for key in GROUP_LIST_KEYS:
        if key in out:
            out[key] = [moved(g) for g in out[key]]
    text = str(base["text"])
    if len(text) > 1 and text[0].isupper() and text[1].islower():
        text = text[0].lower() + text[1:]  # "At the end" -> "at the end"; "OTR ..." stays
    label = variant.label[:1].upper() + variant.label[1:]
    out |= {"id": f"{base_id}_{name}", "text": f"{label}: {text}"}
    out |= {k: v for k, v in claim.items() if k not in ("of", "variant")}
    return out


def expand_regimes(claim: dict, declared: Sequence[str]) -> list[dict]:
    """A claim with `regimes = [...]` (names of experiments.toml's [[regimes]]) or
    `regimes = "all"` (every one, in their order) stands for one claim per regime: `{regime}`
    in its string fields (and lists of strings) is replaced, and its id gets `_<regime>`.
    ValueError for a regime experiments.toml does not declare."""
    regimes = claim.get("regimes")
    if regimes is None:
        return [claim]
    if regimes == "all":
        regimes = list(declared)
    if not (isinstance(regimes, list) and regimes and all(isinstance(r, str) for r in regimes)):
        raise ValueError('regimes must be "all" or a non-empty list of regime names')
    unknown = [r for r in regimes if r not in declared]
    if unknown:
        raise ValueError(f"regime {unknown[0]!r} is not a [[regimes]] row of experiments.toml "
                         f"({', '.join(declared)})")

    def fill(value: object, regime: str) -> object:
        if isinstance(value, str):
            return value.replace("{regime}", regime)
        if isinstance(value, list):
            return [fill(v, regime) for v in value]
        return value

    out = []
    for regime in regimes:
        one = {k: fill(v, regime) for k, v in claim.items() if k != "regimes"}
        one["id"] = f"{claim['id']}_{regime}"
        one["regime"] = regime
        out.append(one)
    return out


def read_results(profile: str) -> list[dict]:
    """The judged claims of a profile (results/<profile>/claims.json); InputError naming the
    file if it is missing or is not a list of judged claims."""
    path = results_dir(profile) / "claims.json"
    if not path.is_file():
        raise InputError(f"{path} does not exist (run make reproduce PROFILE={profile})")
    try:
        results = json.loads(path.read_text())
        if not isinstance(results, list) or not all(isinstance(r, dict) and "id" in r
                                                    and "verdict" in r for r in results):
            raise ValueError("expected a list of judged claims")
    except ValueError as error:
        raise InputError(f"{path}: {error}") from None
    return results


def check_stored(results: list[dict], profile: str) -> int:
    """0 if the stored claims.json and claims.md equal `results` (the verdicts re-derived
    from summary.json); otherwise 1, naming the first claims that differ."""
    res = results_dir(profile)
    stored = read_results(profile)
    fresh = json.loads(json.dumps(results))
    if stored != fresh:
        ids = {c.get("id") for c in stored} ^ {c["id"] for c in fresh}
        ids |= {a["id"] for a, b in zip(fresh, stored, strict=False) if a != b}
        raise InputError(f"{res / 'claims.json'} is stale: {', '.join(sorted(map(str, ids))[:5])}"
                         f" differ (run python -m pipeline.analysis.claims --profile {profile})")
    if (res / "claims.md").read_text() != claims_markdown(results, profile):
        raise InputError(f"{res / 'claims.md'} is stale (run python -m pipeline.analysis.claims "
                         f"--profile {profile})")
    print(f"{res}/claims.json and claims.md: every verdict follows from summary.json")
    return 0


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.analysis.claims")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 unless claims.json and claims.md are what "
                             "the rules give from summary.json")
    args = parser.parse_args(argv)
    summary = read_summary(results_dir(args.profile) / "summary.json")
    if "groups" not in summary:
        raise InputError(f"{results_dir(args.profile) / 'summary.json'} has no groups")
    claims, settings = load_claims()
    mine = claims_of(claims, args.profile)
    results = holm([judge(claim, summary["groups"], settings) for claim in mine], mine,
                   summary["groups"], settings)
    if args.check:
        return check_stored(results, args.profile)
    markdown = claims_markdown(results, args.profile)
    save_json(results_dir(args.profile) / "claims.json", results)
    save_text(results_dir(args.profile) / "claims.md", markdown)
    print(markdown)
    return 0



if __name__ == "__main__":
    sys.exit(main())
