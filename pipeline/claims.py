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
from collections.abc import Callable
from pathlib import Path

import numpy as np

from infra.atomic import atomic_open, save_json
from infra.cli import InputError, OneLineParser, entry_point
from infra.jsonl import read_json
from infra.paths import ROOT, results_dir
from pipeline.aggregate import final_units, group_score
from pipeline.stats import binomial_interval, difference_ci, t_interval

CLAIMS_FILE = ROOT / "paper" / "claims.toml"
HOLDS, FAILS, UNSURE = "holds", "does not hold", "inconclusive"
APART = "not comparable"  # a paper value on another reward scale than the group's task
NEVER = 2.0  # first-reach fraction of a seed that never reaches the level
DEFAULTS = {"plateau_window": 0.2, "plateau_gain": 0.02}


def _finals(group: dict) -> np.ndarray:
    return final_units(group)[0]


def _diff(groups: dict, a: str, b: str) -> tuple[float, float, float, str]:
    """a − b over the groups' independent units (dataset seeds for replicated groups);
    ValueError if one group's units are datasets and the other's training seeds."""
    task_a, task_b = groups[a].get("task"), groups[b].get("task")
    if task_a != task_b:
        raise ValueError(f"{a} (task {task_a}) and {b} (task {task_b}) are not on one scale")
    (xa, ia, over_a), (xb, ib, over_b) = final_units(groups[a]), final_units(groups[b])
    if over_a != over_b:
        raise ValueError(f"{a} ({over_a}) and {b} ({over_b}) are not on one scale")
    d, low, high, method = difference_ci(xa, xb, ia, ib)
    return d, low, high, f"{method} over {over_a}"


def _score(groups: dict, value: float, difference: bool = False, *, of: str) -> float | None:
    """The normalised score of a return (or a difference) on the task of group `of`."""
    return group_score(groups, value, difference, task=groups[of].get("task"))


def _verdict(inside: bool, outside: bool, low: float, high: float) -> str:
    if math.isnan(low) or math.isnan(high):
        return UNSURE
    return HOLDS if inside else FAILS if outside else UNSURE


def _interval(name: str, group: dict) -> str:
    _, ids, over = final_units(group)
    return f"t over {len(ids)} {over} of {name}"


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
        d, dl, dh, method = _diff(groups, claim["group"], control)
        notes.append(f"return − {control}: {d:+.3f} [{dl:+.3f}, {dh:+.3f}] ({method})")
        above &= dl > 0
        below |= dh < 0
    inside = low >= claim["threshold"] and above
    outside = high < claim["threshold"] or below
    return {"ours": full / episodes, "ci_low": low, "ci_high": high,
            "verdict": _verdict(inside, outside, low, high), "note": "; ".join(notes),
            "interval": f"Clopper-Pearson over {episodes} final episodes of {claim['group']}",
            "score": _score(groups, g["final"]["mean"], of=claim["group"])}


def rule_band(claim: dict, groups: dict, _: dict) -> dict:
    g = groups[claim["group"]]
    values = _finals(g)
    low, high = t_interval(values)
    scale = claim.get("scale_task")
    if scale is not None and g.get("task") != scale:
        return {"ours": float(values.mean()), "ci_low": low, "ci_high": high,
                "verdict": APART, "interval": _interval(claim["group"], g),
                "note": f"the paper's value is on the reward scale of task {scale!r}; "
                        f"{claim['group']} is on task {g.get('task')!r}",
                "score": _score(groups, values.mean(), of=claim["group"])}
    lo_band = claim["paper_value"] - claim["tolerance"]
    hi_band = claim["paper_value"] + claim["tolerance"]
    inside, outside = lo_band <= low and high <= hi_band, high < lo_band or low > hi_band
    return {"ours": float(values.mean()), "ci_low": low, "ci_high": high,
            "verdict": _verdict(inside, outside, low, high),
            "interval": _interval(claim["group"], g),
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


def rule_greater(claim: dict, groups: dict, settings: dict) -> dict:
    d, low, high, method = _diff(groups, claim["a"], claim["b"])
    verdict = _verdict(low > 0, high < 0, low, high)
    notes = []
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
            flat = not math.isnan(gh) and gh < settings["plateau_gain"]
            notes.append(f"{name} gain over the last {settings['plateau_window']:.0%} of "
                         f"{g['final_step']:,} steps: {gain:+.3f} [{gl:+.3f}, {gh:+.3f}]"
                         f"{'' if flat else ' (no plateau yet)'}")
        if not flat and (blocks is None or verdict == blocks):
            if verdict != UNSURE:
                notes.append(f"{name} still climbing: '{verdict}' could be overturned")
            verdict = UNSURE
    return {"ours": d, "ci_low": low, "ci_high": high, "verdict": verdict,
            "note": "; ".join(notes), "interval": method,
            "score": _score(groups, d, difference=True, of=claim["a"])}


def rule_marginal(claim: dict, groups: dict, _: dict) -> dict:
    d, low, high, method = _diff(groups, claim["a"], claim["b"])
    for scale in (claim["scale_low"], claim["scale_high"]):
        _diff(groups, claim["a"], scale)  # the margin must be on the same scale
    gap = groups[claim["scale_high"]]["final"]["mean"] - groups[claim["scale_low"]]["final"]["mean"]
    m = claim["fraction"] * gap
    note = (f"margin {m:.3f} = {claim['fraction']} × ({claim['scale_high']} − "
            f"{claim['scale_low']} = {gap:.3f})")
    if gap <= 0:
        verdict = UNSURE
        note += "; no positive gap to scale by"
    else:
        inside = -m <= low and high <= m and d >= 0
        outside = high < -m or low > m or high < 0
        verdict = _verdict(inside, outside, low, high)
    return {"ours": d, "ci_low": low, "ci_high": high, "verdict": verdict, "note": note,
            "interval": method, "score": _score(groups, d, difference=True, of=claim["a"])}


def first_reach(group: dict, level: float) -> np.ndarray:
    """Per seed: the first evaluation step whose return reaches `level`, as a fraction of the
    final step (NEVER where no evaluation does)."""
    steps = np.asarray(group["curve"]["steps"], dtype=np.float64)
    curve = np.asarray(group["curve_per_seed"], dtype=np.float64)
    budget = max(steps[-1], 1.0)
    out = np.full(curve.shape[0], NEVER)
    for i, row in enumerate(curve):
        hits = np.nonzero(row >= level)[0]
        if hits.size:
            out[i] = steps[hits[0]] / budget
    return out


def rule_early(claim: dict, groups: dict, _: dict) -> dict:
    g = groups[claim["group"]]
    level = claim["fraction"] * groups[claim["reference"]]["final"]["mean"]
    reach = first_reach(g, level)
    low, high = t_interval(reach)
    notes = [f"estimate: first step reaching {level:.3f} (= {claim['fraction']} × "
             f"{claim['reference']}) as a fraction of the {g['final_step']:,}-step budget"]
    if g.get("task") != groups[claim["reference"]].get("task"):
        raise ValueError(f"{claim['group']} and {claim['reference']} are not on one scale "
                         "(different tasks)")
    online_groups = [n for n, o in groups.items()
                     if o.get("kind") == "online" and o.get("task") == g.get("task")]
    for online in online_groups:
        if online in groups:
            r = first_reach(groups[online], level)
            steps = groups[online]["final_step"]
            reached = r[r < NEVER]
            notes.append(f"{online}: {len(reached)}/{len(r)} seeds reach it within "
                         f"{steps:,} env steps")
    return {"ours": float(reach.mean()), "ci_low": low, "ci_high": high,
            "verdict": _verdict(high <= claim["within"], low > claim["within"], low, high),
            "note": "; ".join(notes), "interval": _interval(claim["group"], g), "score": None}


RULES: dict[str, tuple[Callable[[dict, dict, dict], dict], tuple[str, ...]]] = {
    "survives": (rule_survives, ("group", "threshold", "controls")),
    "band": (rule_band, ("group", "paper_value", "tolerance")),
    "greater": (rule_greater, ("a", "b")),
    "marginal": (rule_marginal, ("a", "b", "scale_low", "scale_high", "fraction")),
    "early": (rule_early, ("group", "reference", "fraction", "within")),
}


def groups_named(claim: dict) -> list[str]:
    """Every group a claim reads."""
    names = [claim.get(k) for k in ("group", "a", "b", "scale_low", "scale_high", "reference")]
    names += claim.get("controls", []) + claim.get("plateau", [])
    return [n for n in dict.fromkeys(names) if n]


def judge(claim: dict, groups: dict, settings: dict | None = None) -> dict:
    """The claim with our estimate, its 95 % CI, a computed verdict and a note."""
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
        "dataset seeds for the regime groups, each trained on independently generated",
        "datasets. A still-climbing group (plateau test) blocks only the verdict that more",
        "of its training could overturn. Score: the D4RL-style",
        "normalised score of a return or a difference of returns (0 = zero action, 100 =",
        "expert, both on the claim's task and reward). Claims marked \"Authors' task\" are on",
        "SurRoL's reward scale (the paper's); groups of different tasks are never compared.",
        "Verdicts are computed by `pipeline/claims.py` from `summary.json` with the rules in",
        "`paper/claims.toml`.",
        "",
        "| claim | paper | ours (95 % CI) | score | verdict | how measured |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        ours = "n/a"
        if r["ours"] is not None:
            ours = f"{r['ours']:.3f} [{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}]"
        how = "; ".join(x for x in (r.get("interval"), r.get("note")) if x)
        lines.append(f"| {r['text']} | {r['paper']} | {ours} | {_fmt(r['score'], 1)} | "
                     f"**{r['verdict']}** | {how} |")
    return "\n".join(lines) + "\n"


def load_claims(path: Path = CLAIMS_FILE) -> tuple[list[dict], dict]:
    """The claims of paper/claims.toml and its settings; InputError naming a bad entry."""
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
        claims = data["claim"]
    except (OSError, KeyError, tomllib.TOMLDecodeError) as error:
        raise InputError(f"{path}: cannot read the claims ({error})") from None
    for c in claims:
        if c.get("kind") not in RULES:
            raise InputError(f"{path}: claim {c.get('id', '?')!r} has unknown kind "
                             f"{c.get('kind')!r}")
        missing = [k for k in ("id", "text", "paper", *RULES[c["kind"]][1]) if k not in c]
        if missing:
            raise InputError(f"{path}: claim {c.get('id', '?')!r} lacks {missing}")
        profiles = c.get("profiles")
        if profiles is not None and not (isinstance(profiles, list) and profiles and all(
                isinstance(p, str) for p in profiles)):
            raise InputError(f"{path}: claim {c['id']!r}: profiles must be a non-empty list "
                             "of profile names")
    settings = {k: data.get(k, v) for k, v in DEFAULTS.items()}
    return [one for c in claims for one in expand_regimes(c)], settings


def claims_of(claims: list[dict], profile: str) -> list[dict]:
    """The claims that judge `profile`: those naming it in `profiles` if any claim does,
    otherwise those that name no profile."""
    own = [c for c in claims if profile in c.get("profiles", ())]
    return own or [c for c in claims if "profiles" not in c]


def expand_regimes(claim: dict) -> list[dict]:
    """A claim with `regimes = [...]` stands for one claim per regime: `{regime}` in its
    string fields (and lists of strings) is replaced, and its id gets `_<regime>`."""
    regimes = claim.get("regimes")
    if regimes is None:
        return [claim]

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


def check_stored(results: list[dict], profile: str) -> int:
    """0 if the stored claims.json and claims.md equal `results` (the verdicts re-derived
    from summary.json); otherwise 1, naming the first claims that differ."""
    res = results_dir(profile)
    try:
        stored = json.loads((res / "claims.json").read_text())
    except (OSError, ValueError) as error:
        raise InputError(f"{res / 'claims.json'}: cannot read ({error})") from None
    fresh = json.loads(json.dumps(results))
    if stored != fresh:
        ids = {c.get("id") for c in stored} ^ {c["id"] for c in fresh}
        ids |= {a["id"] for a, b in zip(fresh, stored, strict=False) if a != b}
        raise InputError(f"{res / 'claims.json'} is stale: {', '.join(sorted(map(str, ids))[:5])}"
                         f" differ (run python -m pipeline.claims --profile {profile})")
    if (res / "claims.md").read_text() != claims_markdown(results, profile):
        raise InputError(f"{res / 'claims.md'} is stale (run python -m pipeline.claims "
                         f"--profile {profile})")
    print(f"{res}/claims.json and claims.md: every verdict follows from summary.json")
    return 0


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.claims")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 unless claims.json and claims.md are what "
                             "the rules give from summary.json")
    args = parser.parse_args(argv)
    summary = read_json(results_dir(args.profile) / "summary.json")
    if "groups" not in summary:
        raise InputError(f"{results_dir(args.profile) / 'summary.json'} has no groups")
    claims, settings = load_claims()
    results = [judge(claim, summary["groups"], settings)
               for claim in claims_of(claims, args.profile)]
    if args.check:
        return check_stored(results, args.profile)
    save_json(results_dir(args.profile) / "claims.json", results)
    with atomic_open(results_dir(args.profile) / "claims.md", "w") as handle:
        handle.write(claims_markdown(results, args.profile))
    print(claims_markdown(results, args.profile))
    return 0



if __name__ == "__main__":
    sys.exit(main())
