"""The libraries cross-check (paper/claims.toml `sbx_matches_sb3_libraries`, profile
libraries): sbx's SAC within 10 score points of SB3's, over the last 3 evaluations, Welch t.
It holds for two copies of one learner at a small spread, stays open at the spread 5 seeds
cannot resolve, and fails for a collapsed sbx or a trivial policy in its place."""

import numpy as np

from pipeline.claims import FAILS, HOLDS, UNSURE, claims_of, judge, load_claims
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
