"""The confirmatory Table 2's rules (paper/claims.toml, profile confirm): the mean over the
last five evaluations decides, never one evaluation; Welch t between learners, paired t only
for units that share seed and data; the survival rule against the zero-action policy's own
rate. A trivial policy and the survival-only control must not pass them, a clear case must,
and the stated detectable differences follow from the committed pilot."""

import json

import numpy as np
import pytest

from infra.paths import ROOT
from pipeline.analysis.claims import (
    CLIMBING,
    DECLINING,
    FAILS,
    FLAT,
    HOLDS,
    UNSTABLE,
    UNSURE,
    claims_of,
    judge,
    load_claims,
    plateau_state,
    units,
)
from pipeline.analysis.stats import detectable_difference, mann_whitney_p, welch_power, wilcoxon_p

STEPS = list(range(0, 110_000, 10_000))
CLAIMS = {c["id"]: c for c in load_claims()[0]}
CONFIRM = {c["id"] for c in claims_of(list(CLAIMS.values()), "confirm")}


def curve_group(curves, seeds=None, full=1.0, final=None, task="authors", kind="offline",
                steps=STEPS, replicates=None):
    """A group summary from its per-run curves [runs, evaluations]; `final` the per-run
    (score, full-length fraction) of its final evaluation (None: the last evaluation's
    score and `full`)."""
    curves = np.asarray(curves, dtype=float)
    n = curves.shape[0]
    seeds = list(range(100, 100 + n)) if seeds is None else seeds
    finals = curves[:, -1]
    fe = (finals, np.full(n, full)) if final is None else final
    g = {"seeds": seeds, "final_per_seed": finals.tolist(),
         "final": {"mean": float(finals.mean())}, "task": task, "kind": kind,
         "final_full_length_per_seed": np.full(n, full).tolist(),
         "curve": {"steps": list(steps)}, "curve_per_seed": curves.tolist(),
         "final_step": steps[-1], "episodes_per_evaluation": 10,
         "final_eval": {"episodes": 100, "step": steps[-1],
                        "per_seed": np.asarray(fe[0], float).tolist(),
                        "full_length_per_seed": np.asarray(fe[1], float).tolist()}}
    if replicates is not None:
        g["replicates"] = replicates
        reps = np.asarray(replicates)
        g["final_per_dataset"] = [float(finals[reps == r].mean()) for r in sorted(set(replicates))]
    return g


def flat(level, n=10, sd=0.01, seed=0, **kw):
    rng = np.random.default_rng(seed)
    per_run = level + sd * rng.standard_normal(n)
    noise = 0.003 * rng.standard_normal((n, len(kw.get("steps", STEPS))))
    return curve_group(per_run[:, None] + noise, **kw)


def reference(learner, level, full, n=10, sd=0.03, seed=1):
    rng = np.random.default_rng(seed)
    scores = level + sd * rng.standard_normal(n)
    fractions = np.clip(full + 0.02 * rng.standard_normal(n), 0, 1)
    return {**curve_group(scores[:, None], seeds=list(range(n)), kind="reference", steps=[0],
                          final=(scores, fractions), full=float(full)), "learner": learner}


@pytest.fixture
def base():
    """The confirmatory groups at clear-cut values, references as measured on the task."""
    return {"zero_authors": reference("zero", 0.694, 0.95),
            "random_authors": reference("random", 0.369, 0.24),
            "expert_authors": reference("expert", 0.974, 1.0, sd=0.001),
            "otr10_authors": flat(0.978, sd=0.002, seed=2),
            "constant_authors": flat(0.93, sd=0.03, seed=3),
            "sac_dex_authors": flat(0.89, sd=0.06, seed=4, kind="online"),
            "ddpg_dex_authors": flat(0.50, sd=0.2, seed=5, kind="online")}


def verdict(claim_id, groups):
    return judge(CLAIMS[claim_id], groups)["verdict"]


def test_the_confirm_profile_is_judged_by_its_own_claims_only():
    assert CONFIRM == {"otr_vs_sac_confirm", "sac_vs_ddpg_confirm", "otr_score_confirm",
                       "otr_beats_constant_confirm", "reaches_500_steps_confirm",
                       "otr_beats_constant_authors_low", "otr_beats_bc_authors_low",
                       "otr_near_true_authors_low"}
    for claim_id in CONFIRM:
        claim = CLAIMS[claim_id]
        assert claim["last_evaluations"] == 5 and "plateau" not in claim, claim_id
        if claim["kind"] in ("greater", "marginal"):
            assert claim["test"] in ("welch", "paired"), claim_id


def test_clear_cases_hold(base):
    for claim_id in ("otr_vs_sac_confirm", "sac_vs_ddpg_confirm", "otr_beats_constant_confirm",
                     "reaches_500_steps_confirm"):
        assert verdict(claim_id, base) == HOLDS, claim_id
    band = {**base, "otr10_authors": flat(0.81, sd=0.02)}
    assert verdict("otr_score_confirm", band) == HOLDS


def test_trivial_policies_and_the_survival_control_fail(base):
    zero, random = base["zero_authors"], base["random_authors"]
    # a trained group's curves at the level of a trivial policy (and its own survival rate)
    cases = {
        "zero action": curve_group(np.repeat(np.asarray(zero["final_per_seed"])[:, None],
                                             len(STEPS), axis=1),
                                   final=(zero["final_eval"]["per_seed"],
                                          zero["final_eval"]["full_length_per_seed"])),
        "random": curve_group(np.repeat(np.asarray(random["final_per_seed"])[:, None],
                                        len(STEPS), axis=1),
                              final=(random["final_eval"]["per_seed"],
                                     random["final_eval"]["full_length_per_seed"])),
        "a copy of the constant reward": base["constant_authors"],
    }
    for name, g in cases.items():
        groups = {**base, "otr10_authors": g}
        for claim_id in ("otr_vs_sac_confirm", "otr_beats_constant_confirm",
                         "reaches_500_steps_confirm", "otr_score_confirm"):
            if claim_id == "reaches_500_steps_confirm" and name.endswith("constant reward"):
                continue  # survival is what the constant reward has: it passes (below)
            assert verdict(claim_id, groups) != HOLDS, (claim_id, name)
        # against a DDPG above standing still (one below it loses to the zero action too,
        # which the claims table's substitute column, zero_authors, then shows)
        if name in ("zero action", "random"):
            ddpg = flat(0.80, sd=0.05, seed=6, kind="online")
            assert verdict("sac_vs_ddpg_confirm", {**base, "sac_dex_authors": g,
                                                   "ddpg_dex_authors": ddpg}) != HOLDS, name
    assert judge(CLAIMS["sac_vs_ddpg_confirm"], base)["also"]["zero_authors"] == HOLDS
    # the survival rule is passed by the survival-only control too, and the claims table
    # says so; the random policy in OTR's place fails it
    also = judge(CLAIMS["reaches_500_steps_confirm"], base)["also"]
    assert also == {"constant_authors": HOLDS, "random_authors": FAILS}


def test_one_collapsed_last_evaluation_does_not_decide(base):
    """Two SAC seeds that drop at the last evaluation only (the pilot's case) leave the mean of
    the last five evaluations, the statistic, almost where it was."""
    sac = base["sac_dex_authors"]
    curves = np.asarray(sac["curve_per_seed"])
    dropped = curves.copy()
    dropped[[2, 4], -1] = 0.35
    collapsed = curve_group(dropped, kind="online")
    before, after = units(sac, CLAIMS["otr_vs_sac_confirm"])[0], units(
        collapsed, CLAIMS["otr_vs_sac_confirm"])[0]
    assert abs(after.mean() - before.mean()) < 0.03
    assert verdict("otr_vs_sac_confirm", {**base, "sac_dex_authors": collapsed}) == HOLDS
    # the last evaluation alone would have moved by ten times as much
    assert abs(collapsed["final"]["mean"] - sac["final"]["mean"]) > 0.1


def test_welch_between_learners_even_when_their_seeds_match(base):
    result = judge(CLAIMS["otr_vs_sac_confirm"], base)
    assert result["interval"].startswith("Welch t over training seeds")
    assert "Mann-Whitney U p =" in result["note"]
    paired = judge(CLAIMS["otr_beats_constant_confirm"], base)
    assert paired["interval"].startswith("paired t") and "Wilcoxon" in paired["note"]
    # paired units must really match: other seeds cannot be paired
    other = {**base, "constant_authors": flat(0.93, sd=0.03, seeds=list(range(10)))}
    assert verdict("otr_beats_constant_confirm", other) == UNSURE
    assert "do not share" in judge(CLAIMS["otr_beats_constant_confirm"], other)["note"]


def test_survival_is_judged_against_standing_still(base):
    # completing every episode beats standing still's 95 %, whatever a fixed 0.9 would say
    assert verdict("reaches_500_steps_confirm", base) == HOLDS
    # 95 % full length, as the zero action: not more often than standing still
    same = flat(0.978, sd=0.002, seed=2)
    same["final_eval"]["full_length_per_seed"] = base["zero_authors"]["final_eval"][
        "full_length_per_seed"]
    assert verdict("reaches_500_steps_confirm", {**base, "otr10_authors": same}) != HOLDS
    # fewer full-length episodes than standing still: does not hold
    worse = flat(0.978, sd=0.002, seed=2)
    worse["final_eval"]["full_length_per_seed"] = [0.5] * 10
    assert verdict("reaches_500_steps_confirm", {**base, "otr10_authors": worse}) == FAILS


def test_final_evaluation_is_reported_beside_not_judged(base):
    result = judge(CLAIMS["otr_vs_sac_confirm"], base)
    assert "final evaluation (100 episodes per run)" in result["note"]
    bad_final = {**base, "otr10_authors": {**base["otr10_authors"], "final_eval": {
        **base["otr10_authors"]["final_eval"], "per_seed": [0.1] * 10}}}
    assert judge(CLAIMS["otr_vs_sac_confirm"], bad_final)["verdict"] == HOLDS


def test_regime_claims_on_the_authors_low_data():
    reps = list(range(5))
    seeds = [100 + 101 * r for r in reps]

    def replicated(level, sd, seed):
        g = flat(level, n=5, sd=sd, seed=seed, seeds=seeds, replicates=reps,
                 steps=list(range(0, 55_000, 5_000)))
        return g

    otr = replicated(0.85, 0.02, 1)
    true = {**otr, "curve_per_seed": (np.asarray(otr["curve_per_seed"]) + 0.003).tolist()}
    groups = {"otr10_authors_low": otr,
              "constant_authors_low": replicated(0.70, 0.02, 2),
              "bc_authors_low": replicated(0.60, 0.05, 3),
              "true_reward_authors_low": true,
              "zero_authors": reference("zero", 0.694, 0.95),
              "expert_authors": reference("expert", 0.974, 1.0, sd=0.001)}
    assert verdict("otr_beats_constant_authors_low", groups) == HOLDS
    assert verdict("otr_beats_bc_authors_low", groups) == HOLDS
    # the constant reward in OTR's place does not beat itself, and BC does not beat BC
    copy = {**groups, "otr10_authors_low": groups["constant_authors_low"]}
    assert verdict("otr_beats_constant_authors_low", copy) != HOLDS
    assert verdict("otr_beats_bc_authors_low", {
        **groups, "otr10_authors_low": groups["bc_authors_low"]}) != HOLDS
    # within 4 points (0.011) of the true reward: holds 0.003 below it; BC's level does not
    assert verdict("otr_near_true_authors_low", groups) == HOLDS, judge(
        CLAIMS["otr_near_true_authors_low"], groups)
    assert verdict("otr_near_true_authors_low", {
        **groups, "otr10_authors_low": groups["bc_authors_low"]}) == FAILS


def test_plateau_states_say_which_way_a_curve_moves():
    assert plateau_state(-0.01, 0.01, 0.02) == FLAT
    assert plateau_state(0.01, 0.05, 0.02) == CLIMBING
    assert plateau_state(-0.3, -0.01, 0.02) == DECLINING
    assert plateau_state(-0.43, 0.13, 0.02) == UNSTABLE  # the pilot's SAC
    assert plateau_state(float("nan"), float("nan"), 0.02) == UNSTABLE


def test_exact_rank_tests():
    assert mann_whitney_p([1, 2, 3, 4, 5], [6, 7, 8, 9, 10]) == pytest.approx(2 / 252)
    assert wilcoxon_p(np.arange(1.0, 11.0)) == pytest.approx(2 / 1024)
    assert mann_whitney_p([1.0, 1.0], [1.0, 1.0]) == pytest.approx(1.0)


def test_detectable_difference_has_the_power_it_claims():
    d = detectable_difference(0.1, 10, 0.1, 10)
    assert welch_power(d, 0.1, 10, 0.1, 10) == pytest.approx(0.8, abs=1e-6)
    # the normal approximation (z 1.96 + 0.84) is a little smaller at 18 degrees of freedom
    assert 0.125 < d < 0.14


def test_stated_detectable_differences_follow_from_the_pilot():
    pilot = json.loads((ROOT / "results" / "table2" / "summary.json").read_text())["groups"]
    for claim_id in CONFIRM:
        claim = CLAIMS[claim_id]
        if "detectable" not in claim:
            continue
        sd = [units(pilot[name], claim)[0].std(ddof=1) for name in claim["pilot"]]
        assert round(detectable_difference(sd[0], 10, sd[1], 10), 3) == pytest.approx(
            claim["detectable"], abs=5e-4), claim_id
