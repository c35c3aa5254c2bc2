"""The libraries cross-check (paper/claims.toml `sbx_matches_sb3_libraries`, profile
libraries): sbx's SAC within 10 score points of SB3's, over the last 3 evaluations, Welch t.
It holds for two copies of one learner at a small spread, stays open at the spread 5 seeds
cannot resolve, and fails for a collapsed sbx or a trivial policy in its place."""

import numpy as np

from pipeline.analysis.claims import FAILS, HOLDS, UNSURE, claims_of, judge, load_claims
from tests.pipeline.test_confirm_claims import curve_group, reference

STEPS = list(range(0, 35_000, 5_000))
CLAIMS = {c["id"]: c for c in load_claims()[0]}
LIBRARIES = {c["id"] for c in claims_of(list(CLAIMS.values()), "libraries")}


def sac(level, sd, seed):
    rng = np.random.default_rng(seed)
    runs = level + sd * rng.standard_normal(5)
    noise = 0.002 * rng.standard_normal((5, len(STEPS)))
    return curve_group(runs[:, None] + noise, seeds=list(range(200, 205)), kind="online",
                       steps=STEPS)


def groups(sbx):
    return {"zero_authors": reference("zero", 0.694, 0.95),
            "expert_authors": reference("expert", 0.974, 1.0, sd=0.001),
            "sac_dex_sb3_authors": sac(0.90, 0.004, seed=1), "sac_dex_authors": sbx}


def verdict(sbx):
    return judge(CLAIMS["sbx_matches_sb3_libraries"], groups(sbx))["verdict"]


def test_the_profile_is_judged_by_the_cross_check_only():
    assert LIBRARIES == {"sbx_matches_sb3_libraries"}
    claim = CLAIMS["sbx_matches_sb3_libraries"]
    assert claim["test"] == "welch" and claim["last_evaluations"] == 3


def test_two_libraries_that_agree_pass_and_a_spread_five_seeds_cannot_resolve_stays_open():
    assert verdict(sac(0.901, 0.004, seed=2)) == HOLDS
    assert verdict(sac(0.90, 0.06, seed=3)) == UNSURE


def test_a_collapsed_library_and_a_trivial_policy_fail():
    assert verdict(sac(0.70, 0.01, seed=4)) == FAILS
    zero = groups(None)["zero_authors"]
    standing_still = curve_group(np.repeat(np.asarray(zero["final_per_seed"][:5])[:, None],
                                           len(STEPS), axis=1), seeds=list(range(200, 205)),
                                 kind="online", steps=STEPS)
    assert verdict(standing_still) == FAILS


def test_the_rule_reads_the_last_three_evaluations_by_welch_not_the_final_one():
    """A drop at the final evaluation only, larger than the margin there but not over the
    last three, leaves the claim holding; the interval is Welch's over training seeds."""
    dropped = sac(0.901, 0.004, seed=2)
    per_seed = np.asarray(dropped["curve_per_seed"])
    per_seed[:, -1] -= 0.06  # the margin is 10 points = about 0.028 normalised return
    dropped = curve_group(per_seed, seeds=list(range(200, 205)), kind="online", steps=STEPS)
    result = judge(CLAIMS["sbx_matches_sb3_libraries"], groups(dropped))
    assert result["verdict"] == HOLDS, result
    assert "Welch" in result["interval"] and "last 3 evaluations" in result["interval"]
    assert "Mann-Whitney" in result["note"]
    final_only = {k: v for k, v in CLAIMS["sbx_matches_sb3_libraries"].items()
                  if k != "last_evaluations"}
    assert judge(final_only, groups(dropped))["verdict"] == FAILS
