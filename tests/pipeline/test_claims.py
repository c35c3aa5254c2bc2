"""Every claim rule of paper/claims.toml: a trivial policy (zero action, random, a flat
curve) must not pass it, and a clear-cut case must."""

import numpy as np
import pytest

from pipeline.analysis.claims import (
    APART,
    EQUIV,
    FAILS,
    HOLDS,
    UNSURE,
    claims_markdown,
    judge,
    load_claims,
)
from pipeline.analysis.stats import difference_ci, t_interval

STEPS = [0, 1000, 2000, 3000, 4000, 5000]
RNG = np.random.default_rng(0)


@pytest.fixture(autouse=True)
def _same_draws():
    """Every test draws the same numbers, whichever tests ran before it in this process
    (pytest-xdist hands each worker its own share and order)."""
    global RNG
    RNG = np.random.default_rng(0)


def group(finals, rise=0.0, full=1.0, seeds=None, steps=STEPS, noise=0.005):
    """A group summary whose per-seed curve ends at `finals` and rose by `rise` over its
    last 20 % of steps (0: flat from the first evaluation on)."""
    finals = np.asarray(finals, dtype=float)
    n, k = len(finals), len(steps)
    curve = np.repeat(finals[:, None], k, axis=1)
    curve[:, -1:] = finals[:, None]
    curve[:, :-1] -= rise
    curve += RNG.normal(0, noise, curve.shape) * (np.arange(k) < k - 1)
    seeds = list(range(n)) if seeds is None else seeds
    return {"seeds": seeds, "final_per_seed": finals.tolist(),
            "final": {"mean": float(finals.mean())},
            "final_full_length_per_seed": np.full(n, full).tolist(),
            "curve": {"steps": list(steps)}, "curve_per_seed": curve.tolist(),
            "final_step": steps[-1], "episodes_per_evaluation": 10}


def spread(mean, n=10, sd=0.01):
    return mean + sd * RNG.standard_normal(n)


@pytest.fixture
def refs():
    """References as measured on the square task: zero action, BC, true reward, expert."""
    return {"zero": group(spread(0.42), full=0.97, steps=[0]),
            "random": group(spread(0.21, sd=0.04), full=0.05, steps=[0]),
            "expert": group(spread(0.95, sd=0.002), steps=[0]),
            "bc": group(spread(0.80, n=5, sd=0.02), seeds=list(range(5))),
            "true_reward": group(spread(0.96, n=5, sd=0.003), seeds=list(range(5)))}


CLAIMS = {c["id"]: c for c in load_claims()[0]}
# the confirmatory profile's rules: tests/pipeline/test_confirm_claims.py
LIBRARIES = {"sbx_matches_sb3_libraries"}  # tests/pipeline/test_libraries_claim.py
CONFIRM = {"otr_vs_sac_confirm", "sac_vs_ddpg_confirm", "otr_score_confirm",
           "otr_beats_constant_confirm", "reaches_500_steps_confirm",
           "otr_beats_constant_authors_low", "otr_beats_bc_authors_low",
           "otr_near_true_authors_low"}


def verdict(claim_id, groups, **override):
    return judge({**CLAIMS[claim_id], **override}, groups)["verdict"]


def trivial(refs):
    """Groups that copy a trivial policy into the place of the claimed method."""
    zero = refs["zero"]
    return {"zero action": group(zero["final_per_seed"], full=0.97),
            "random": group(refs["random"]["final_per_seed"], full=0.05),
            "flat at BC level": group(spread(0.80), full=1.0)}


def test_every_claim_of_the_file_has_a_test_here():
    tested = {"reaches_500_steps", "otr_score", "demos_marginal", "otr_vs_sac", "sac_vs_ddpg",
              "early_high_performance", "otr_beats_constant_headline"}
    tested |= {f"{c}_{r}" for c in ("otr_beats_constant", "otr_beats_bc", "otr_near_true")
               for r in REGIMES}
    tested |= set(AUTHORS) | set(TABLE2) | CONFIRM | LIBRARIES
    assert set(CLAIMS) == tested


def test_survival_needs_more_than_standing_still(refs):
    for name, g in trivial(refs).items():
        assert verdict("reaches_500_steps", {**refs, "otr10": g}) != HOLDS, name
    good = group(spread(0.93), full=1.0)
    assert verdict("reaches_500_steps", {**refs, "otr10": good}) == HOLDS
    # Full-length episodes but a return no better than BC's: not shown; clearly worse: fails.
    assert verdict("reaches_500_steps", {**refs, "otr10": group(spread(0.79), full=1.0)}) \
        != HOLDS
    assert verdict("reaches_500_steps", {**refs, "otr10": group(spread(0.70), full=1.0)}) \
        == FAILS


def test_band(refs):
    for name in ("zero action", "random"):  # a BC-level curve may sit in the paper's band
        groups = on_authors({**refs, "otr10": trivial(refs)[name]})
        assert verdict("otr_score_authors", groups) == FAILS, name
    assert verdict("otr_score_authors", on_authors({**refs, "otr10": group(spread(0.81))})) \
        == HOLDS
    # On our square the paper's 0.81 (SurRoL's reward) is on another scale: no verdict.
    square = {**refs, "otr10": {**group(spread(0.81)), "task": "square"}}
    result = judge(CLAIMS["otr_score"], square)
    assert result["verdict"] == APART and "reward scale" in result["note"]


def test_greater_needs_both_a_difference_and_plateaus(refs):
    sac, ddpg = group(spread(0.85, n=5)), group(spread(0.70, n=5))
    assert verdict("sac_vs_ddpg", {**refs, "sac": sac, "ddpg": ddpg}) == HOLDS
    assert verdict("sac_vs_ddpg", {**refs, "sac": ddpg, "ddpg": sac}) == FAILS
    # The same final scores while DDPG, behind, is still climbing: inconclusive.
    climbing = group(spread(0.70, n=5), rise=0.08)
    assert verdict("sac_vs_ddpg", {**refs, "sac": sac, "ddpg": climbing}) == UNSURE
    # A trivial method in OTR's place does not beat SAC.
    for name, g in trivial(refs).items():
        assert verdict("otr_vs_sac", {**refs, "otr10": g, "sac": sac}) != HOLDS, name
    assert verdict("otr_vs_sac", {**refs, "otr10": group(spread(0.93)), "sac": sac}) == HOLDS


def test_marginal_is_small_next_to_the_bc_true_reward_gap_and_in_the_papers_direction(refs):
    otr10 = group(spread(0.90))
    same = group(np.asarray(otr10["final_per_seed"]) - 0.002)
    assert verdict("demos_marginal", {**refs, "otr10": otr10, "otr1": same}) == HOLDS
    # 1 demo clearly better: the paper's direction fails even if the gap is small.
    better1 = group(np.asarray(otr10["final_per_seed"]) + 0.01)
    assert verdict("demos_marginal", {**refs, "otr10": otr10, "otr1": better1}) == FAILS
    # A trivial policy against OTR, or OTR against the true-reward reference: not marginal.
    for name, g in trivial(refs).items():
        assert verdict("demos_marginal", {**refs, "otr10": otr10, "otr1": g}) == FAILS, name
    far = verdict("demos_marginal", {**refs, "otr10": otr10, "otr1": refs["true_reward"]})
    assert far == FAILS
    # Indistinguishable within the margin: an equivalence, not the paper's "better".
    noisy = group(np.asarray(otr10["final_per_seed"]) + 0.004 * RNG.standard_normal(10))
    assert verdict("demos_marginal", {**refs, "otr10": otr10, "otr1": noisy}) == EQUIV
    # No zero-action and expert references to convert the fixed margin: open.
    bare = {k: v for k, v in refs.items() if k not in ("zero", "expert")}
    assert verdict("demos_marginal", {**bare, "otr10": otr10, "otr1": same}) == UNSURE


def test_margins_are_fixed_numbers_in_score_points():
    for claim in CLAIMS.values():
        if claim["kind"] == "marginal":
            assert isinstance(claim["margin"], float) and 0 < claim["margin"] <= 10
            assert not {"scale_low", "scale_high", "fraction"} & set(claim), claim["id"]


def test_early_needs_reaching_the_experts_level_early(refs):
    for name, g in trivial(refs).items():
        assert verdict("early_high_performance", {**refs, "otr10": g}) == FAILS, name
    late = group(spread(0.93), rise=0.3)  # reaches the level only at the last evaluation
    assert verdict("early_high_performance", {**refs, "otr10": late}) == FAILS
    early = group(spread(0.93))  # at the level from the first evaluation on
    early["curve_per_seed"] = [[0.1] + row[1:] for row in early["curve_per_seed"]]
    assert verdict("early_high_performance", {**refs, "otr10": early}) == HOLDS
    # the same first step under another budget reads the same (steps, not a fraction)
    longer = group(spread(0.93), steps=[0, 1000, 2000, 5000, 10000, 20000])
    longer["curve_per_seed"] = [[0.1] + row[1:] for row in longer["curve_per_seed"]]
    assert verdict("early_high_performance", {**refs, "otr10": longer}) == HOLDS
    # three seeds, all early: too few to say "most seeds" (exact lower bound 0.29)
    three = group(spread(0.93, n=3))
    three["curve_per_seed"] = [[0.1] + row[1:] for row in three["curve_per_seed"]]
    assert verdict("early_high_performance", {**refs, "otr10": three}) == UNSURE
    # not there yet at the end of a budget shorter than the window: open, not a failure
    short = group(spread(0.5), steps=[0, 500, 1000])
    assert verdict("early_high_performance", {**refs, "otr10": short}) == UNSURE


def test_a_missing_group_or_a_single_seed_is_inconclusive(refs):
    assert verdict("otr_score_authors", on_authors(refs)) == UNSURE
    one = group([0.81])
    assert verdict("otr_score_authors", on_authors({**refs, "otr10": one})) == UNSURE


def test_t_intervals_are_wider_than_the_percentile_bootstrap_at_five_seeds():
    values = np.array([0.80, 0.84, 0.78, 0.86, 0.83])
    low, high = t_interval(values)
    assert low < values.mean() < high
    assert high - low == pytest.approx(2 * 2.776 * values.std(ddof=1) / np.sqrt(5), rel=1e-3)
    _, pl, ph, method = difference_ci(values, values - 0.01, [0, 1, 2, 3, 4], [0, 1, 2, 3, 4])
    assert method == "paired t" and pl == pytest.approx(0.01) and ph == pytest.approx(0.01)
    _, wl, wh, method = difference_ci(values, values[::-1] - 0.01)
    assert method == "Welch t" and wl < 0.01 < wh


REGIMES = ("mixed", "medium", "low", "replay")


def replicated(dataset_means, sd=0.003):
    """A group trained on len(dataset_means) dataset replicates, one training seed each."""
    means = np.asarray(dataset_means, dtype=float)
    g = group(means + sd * RNG.standard_normal(means.size), seeds=[0] * means.size)
    g["replicates"] = list(range(means.size))
    g["final_per_dataset"] = g["final_per_seed"]
    return g


def regime(refs, name, **groups):
    """Reference groups plus `groups` named <group>_<name>."""
    return {**refs, **{f"{k}_{name}": v for k, v in groups.items()}}


def test_regime_claims_expand_per_regime():
    for r in REGIMES:
        assert CLAIMS[f"otr_beats_constant_{r}"]["a"] == f"otr10_{r}"
        assert CLAIMS[f"otr_near_true_{r}"]["b"] == f"otr10_{r}"
        assert CLAIMS[f"otr_near_true_{r}"]["direction"] is False
        assert "{regime}" not in CLAIMS[f"otr_beats_bc_{r}"]["text"]


def test_otr_must_beat_the_constant_reward_and_bc_on_the_same_datasets(refs):
    datasets = np.array([0.70, 0.78, 0.74])  # dataset variance larger than the effect
    constant, bc = replicated(datasets), replicated(datasets - 0.2)
    for claim, control in (("otr_beats_constant", "constant"), ("otr_beats_bc", "bc")):
        groups = {"constant": constant, "bc": bc}
        copy = {**groups, "otr10": replicated(final_units_of(groups[control]), sd=0.0)}
        assert verdict(f"{claim}_low", regime(refs, "low", **copy)) != HOLDS  # a copy
        zero_like = {**groups, "otr10": replicated([0.42, 0.42, 0.42])}
        assert verdict(f"{claim}_low", regime(refs, "low", **zero_like)) == FAILS
        better = {**groups, "otr10": replicated(datasets + 0.05)}
        assert verdict(f"{claim}_low", regime(refs, "low", **better)) == HOLDS


def final_units_of(g):
    return np.asarray(g["final_per_dataset"])


def test_otr_near_true_needs_more_than_bc(refs):
    datasets = np.array([0.70, 0.78, 0.74])
    base = {"true_reward": replicated(datasets + 0.2), "bc": replicated(datasets - 0.2)}
    at_bc = {**base, "otr10": replicated(datasets - 0.2)}
    assert verdict("otr_near_true_medium", regime(refs, "medium", **at_bc)) == FAILS
    zero = {**base, "otr10": replicated([0.42, 0.42, 0.42])}
    assert verdict("otr_near_true_medium", regime(refs, "medium", **zero)) == FAILS
    close = {**base, "otr10": replicated(datasets + 0.199)}
    assert verdict("otr_near_true_medium", regime(refs, "medium", **close)) == HOLDS


def test_one_dataset_against_several_is_inconclusive(refs):
    groups = regime(refs, "mixed", otr10=replicated([0.9, 0.9, 0.9]),
                    constant=group(spread(0.5, n=3)))
    result = judge(CLAIMS["otr_beats_constant_mixed"], groups)
    assert result["verdict"] == UNSURE and "not on one scale" in result["note"]


# The authors' task: each claim is its square-task counterpart on the groups <name>_authors.
AUTHORS = {"reaches_500_steps_authors": "reaches_500_steps", "otr_score_authors": None,
           "demos_marginal_authors": "demos_marginal", "otr_vs_sac_authors": "otr_vs_sac",
           "sac_vs_ddpg_authors": "sac_vs_ddpg",
           "early_high_performance_authors": "early_high_performance",
           "otr_beats_constant_authors": None, "otr_beats_bc_authors": None}


def on_authors(groups, task="authors"):
    """The groups renamed <name>_authors, each on the authors' task."""
    return {f"{k}_authors": {**v, "task": task, "learner": v.get("learner", k)}
            for k, v in groups.items()}


def test_authors_claims_read_only_the_authors_groups():
    for claim_id in AUTHORS:
        names = [CLAIMS[claim_id].get(k) for k in ("group", "a", "b", "reference")]
        assert all(n.endswith("_authors") for n in names if n), claim_id


def test_authors_claims_judge_like_their_square_counterparts(refs):
    sac, ddpg = group(spread(0.85, n=5)), group(spread(0.70, n=5))
    cases = {**trivial(refs), "good": group(spread(0.93), full=1.0),
             "at the paper's score": group(spread(0.81))}
    for claim_id, square in AUTHORS.items():
        if square is None:
            continue
        for name, g in cases.items():
            groups = {**refs, "otr10": g, "otr1": g, "sac": sac, "ddpg": ddpg}
            expected = verdict(square, groups)
            assert verdict(claim_id, on_authors(groups)) == expected, (claim_id, name)
            # (a BC-level curve may sit in the paper's band; demos_marginal compares OTR
            # with itself here; sac_vs_ddpg does not read OTR)
            exempt = square in ("demos_marginal", "sac_vs_ddpg") or (
                square == "otr_score" and name == "flat at BC level")
            if name in trivial(refs) and not exempt:
                assert expected != HOLDS, (claim_id, name)


def test_headline_otr_must_beat_the_constant_reward(refs):
    """On the headline data: trivial policies and a copy of the constant reward fail the rule;
    a clear gain over it holds; the true reward in OTR's place is judged beside it."""
    constant = group(spread(0.90, n=3, sd=0.01))
    base = {**refs, "constant": constant}
    cases = {**trivial(refs), "a copy of the constant reward": group(
        constant["final_per_seed"], seeds=constant["seeds"])}
    for name, g in cases.items():
        assert verdict("otr_beats_constant_headline", {**base, "otr10": g}) != HOLDS, name
    result = judge(CLAIMS["otr_beats_constant_headline"],
                   {**base, "otr10": group(spread(0.95, sd=0.003))})
    assert result["verdict"] == HOLDS and set(result["also"]) == {"true_reward"}


def test_authors_otr_must_beat_constant_and_bc(refs):
    constant, bc = group(spread(0.70, n=5)), group(spread(0.60, n=5))
    for claim_id in ("otr_beats_constant_authors", "otr_beats_bc_authors"):
        control = group(spread(0.70 if "constant" in claim_id else 0.60, n=5))
        copy = on_authors({**refs, "constant": constant, "bc": bc, "otr10": control})
        assert verdict(claim_id, copy) != HOLDS
        zero_like = on_authors({**refs, "constant": constant, "bc": bc,
                                "otr10": group(refs["zero"]["final_per_seed"][:5])})
        assert verdict(claim_id, zero_like) == FAILS
        better = on_authors({**refs, "constant": constant, "bc": bc,
                             "otr10": group(spread(0.85, n=5))})
        assert verdict(claim_id, better) == HOLDS


def test_groups_on_different_tasks_are_never_compared(refs):
    groups = {**on_authors(refs), "otr10_authors": {**group(spread(0.93)), "task": "square"},
              "sac_authors": {**group(spread(0.5, n=5)), "task": "authors"}}
    result = judge(CLAIMS["otr_vs_sac_authors"], groups)
    assert result["verdict"] == UNSURE and "not on one scale" in result["note"]
    # The score of an authors' group uses the authors' zero-action and expert references.
    refs_square = {k: {**v, "task": "square", "learner": k} for k, v in refs.items()}
    zero_a = {**group(spread(0.70), steps=[0]), "task": "authors", "learner": "zero"}
    expert_a = {**group(spread(0.97), steps=[0]), "task": "authors", "learner": "expert"}
    otr = {**group(spread(0.835)), "task": "authors"}
    mixed = {**refs_square, "zero_authors": zero_a, "expert_authors": expert_a,
             "otr10_authors": otr}
    score = judge(CLAIMS["otr_score_authors"], mixed)["score"]
    zero, expert = zero_a["final"]["mean"], expert_a["final"]["mean"]
    assert score == pytest.approx(100 * (otr["final"]["mean"] - zero) / (expert - zero))


def test_full_length_fractions_get_binomial_intervals_over_episodes(refs):
    """30 of 30 full-length episodes: the exact lower bound (0.884) is below 0.9, so the
    rule cannot say 'consistently'; 100 of 100 (0.964) can."""
    three = group(spread(0.93, n=3), full=1.0)
    result = judge(CLAIMS["reaches_500_steps"], {**refs, "otr10": three})
    assert result["verdict"] == UNSURE
    assert result["ci_low"] == pytest.approx(0.8843, abs=1e-4) and result["ci_high"] == 1.0
    assert "30/30 episodes" in result["note"]
    ten = group(spread(0.93), full=1.0)
    result = judge(CLAIMS["reaches_500_steps"], {**refs, "otr10": ten})
    assert result["verdict"] == HOLDS and result["ci_low"] == pytest.approx(0.9638, abs=1e-4)
    # the zero action's 97 % of full-length episodes is below 0.9 at its lower bound? no:
    # its return is what fails it (above); a policy lasting 80 % of episodes fails outright
    short = group(spread(0.93), full=0.8)
    assert judge(CLAIMS["reaches_500_steps"], {**refs, "otr10": short})["verdict"] == FAILS


def test_a_climbing_group_blocks_only_the_verdict_more_training_could_overturn(refs):
    low, high = group(spread(0.40, n=5)), group(spread(0.85, n=5))
    climbing_low = group(spread(0.40, n=5), rise=0.08)
    climbing_high = group(spread(0.85, n=5), rise=0.08)
    # b climbing and behind: a "holds" could be overturned by more of b's training
    assert verdict("sac_vs_ddpg", {**refs, "sac": high, "ddpg": climbing_low}) == UNSURE
    # a climbing and ahead: its "holds" stands (more training only widens the gap)
    assert verdict("sac_vs_ddpg", {**refs, "sac": climbing_high, "ddpg": low}) == HOLDS
    # a climbing and behind: its "does not hold" could be overturned
    assert verdict("sac_vs_ddpg", {**refs, "sac": climbing_low, "ddpg": high}) == UNSURE
    # b climbing and ahead: "does not hold" stands
    assert verdict("sac_vs_ddpg", {**refs, "sac": low, "ddpg": climbing_high}) == FAILS
    # the zero action against a climbing SAC already above it: SAC's lead cannot shrink
    zero = group(refs["zero"]["final_per_seed"][:5], full=0.97)
    assert verdict("otr_vs_sac", {**refs, "otr10": zero, "sac": climbing_high}) == FAILS


# The Table 2 budget (profile table2): the authors' groups, judged only there.
TABLE2 = {"otr_vs_sac_table2": "otr_vs_sac_authors", "sac_vs_ddpg_table2": "sac_vs_ddpg_authors",
          "otr_score_table2": "otr_score_authors",
          "otr_beats_constant_table2": "otr_beats_constant_authors",
          "reaches_500_steps_table2": None}


def test_table2_claims_judge_the_table2_profile_only():
    from pipeline.analysis.claims import claims_of

    claims = list(CLAIMS.values())
    assert {c["id"] for c in claims_of(claims, "table2")} == set(TABLE2)
    standard = {c["id"] for c in claims_of(claims, "standard")}
    assert not standard & set(TABLE2) and "otr_vs_sac_authors" in standard
    for claim_id, twin in TABLE2.items():
        names = [CLAIMS[claim_id].get(k) for k in ("group", "a", "b")]
        assert all(n.endswith("_authors") for n in names if n), claim_id
        if twin is not None:
            assert CLAIMS[claim_id]["kind"] == CLAIMS[twin]["kind"]


def test_table2_rules_fail_trivial_policies(refs):
    sac, ddpg = group(spread(0.85, n=5)), group(spread(0.70, n=5))
    # three seeds: a flat curve's gain interval is wide (t with 2 df), so the clear-cut
    # case's control is flat to within evaluation noise of 0.001
    constant = group(spread(0.80, n=3), noise=0.001)
    base = {**refs, "sac": sac, "ddpg": ddpg, "constant": constant}
    cases = {**trivial(refs), "a copy of the constant reward": group(
        constant["final_per_seed"], seeds=constant["seeds"])}
    del cases["flat at BC level"]  # no BC on the Table 2 budget; the constant reward instead
    for name, g in cases.items():
        groups = on_authors({**base, "otr10": g})
        for claim_id in ("otr_vs_sac_table2", "otr_beats_constant_table2",
                         "reaches_500_steps_table2"):
            assert verdict(claim_id, groups) != HOLDS, (claim_id, name)
    good = on_authors({**base, "otr10": group(spread(0.93, n=5), full=1.0)})
    for claim_id in ("otr_vs_sac_table2", "otr_beats_constant_table2",
                     "reaches_500_steps_table2", "sac_vs_ddpg_table2"):
        assert verdict(claim_id, good) == HOLDS, claim_id
    assert verdict("otr_score_table2", on_authors({**base, "otr10": group(spread(0.81))})) \
        == HOLDS


def test_stored_standard_verdicts_follow_from_the_stored_summary():
    """`pipeline.analysis.claims --check` (make test): the committed claims.json and claims.md
    are what the rules give from summary.json, and a changed verdict is caught."""
    import json

    from infra.cli import InputError
    from infra.paths import results_dir
    from pipeline.analysis import claims

    assert claims.main(["--profile", "standard", "--check"]) == 0
    stored = json.loads((results_dir("standard") / "claims.json").read_text())
    stored[0] = {**stored[0], "verdict": FAILS if stored[0]["verdict"] != FAILS else HOLDS}
    with pytest.raises(InputError, match="stale"):
        claims.check_stored(stored, "standard")


def test_the_same_rule_is_judged_with_each_control_in_the_methods_place(refs):
    """Specificity: `substitutes` put a control where the claimed method stands; the table
    shows which controls pass too."""
    from pipeline.analysis.claims import claims_markdown

    good = group(spread(0.93), full=1.0)
    result = judge(CLAIMS["reaches_500_steps"], {**refs, "otr10": good})
    assert result["verdict"] == HOLDS
    assert result["also"]["zero"] == FAILS  # the zero action in OTR's place
    assert set(result["also"]) == {"zero", "bc", "constant", "true_reward"}
    # a true-reward control as good as OTR passes the same rule: the table says so
    strong = {**refs, "otr10": good, "true_reward": group(spread(0.95), full=1.0)}
    result = judge(CLAIMS["reaches_500_steps"], strong)
    assert result["also"]["true_reward"] == HOLDS
    text = claims_markdown([result], "test")
    assert "also passed by true_reward" in text and "Which controls pass the same rule" in text
    # the subject of otr_near_true is its `b`
    assert CLAIMS["otr_near_true_low"]["subject"] == "b"


def test_a_verdict_resting_on_a_group_still_climbing_is_flagged(refs):
    flat, rising = group(spread(0.93), full=1.0), group(spread(0.85, n=5), rise=0.08,
                                                        seeds=list(range(5)))
    result = judge(CLAIMS["reaches_500_steps"], {**refs, "otr10": flat, "bc": rising})
    assert result["climbing"] == ["bc (climbing)"]
    assert "not plateaued: bc" in claims_markdown([result], "test")
    result = judge(CLAIMS["reaches_500_steps"], {**refs, "otr10": flat})
    assert result["climbing"] == []


def test_holm_keeps_a_clear_verdict_and_drops_a_borderline_one(refs):
    from pipeline.analysis.claims import holm

    sac_finals = np.array([0.85, 0.86, 0.84, 0.85, 0.87])
    sac = group(sac_finals, noise=0.0)
    far = group(sac_finals - 0.15, noise=0.0)
    # paired differences 0.004 ± 0.0016: the 95 % interval [0.002, 0.006] excludes 0, but
    # its p-value (about 0.005) is above 0.05 / 26
    near = group(sac_finals - np.array([0.004, 0.006, 0.002, 0.005, 0.003]), noise=0.0)
    claims = [CLAIMS["sac_vs_ddpg"], CLAIMS["otr_score"]] + [CLAIMS["otr_score"]] * 24
    for ddpg, expected in ((far, True), (near, False)):
        groups = {**refs, "otr10": group(spread(0.93)), "sac": sac, "ddpg": ddpg}
        results = [judge(c, groups) for c in claims]
        assert results[0]["verdict"] == HOLDS
        marked = holm(results, claims, groups, {})
        assert marked[0]["holm"] is expected
        assert (marked[0]["p"] < 0.05 / 26) is expected
        assert marked[1]["holm"] is None  # not comparable: nothing to correct


def test_a_variant_claim_is_its_claim_on_the_variants_groups(tmp_path):
    """`of` + `variant`: the claim again with every group moved to the variant's, its text
    prefixed, scale_task dropped on its own task, and keys it sets replacing the inherited."""
    from pipeline.analysis.claims import variant_claim
    from pipeline.grid.experiments import load_grid

    variants = load_grid().variants
    claims, _ = load_claims()
    by_id = {c["id"]: c for c in claims}
    made = variant_claim({"of": "otr_score", "variant": "authors", "paper": "mine"}, by_id,
                         variants)
    assert made["id"] == "otr_score_authors" and made["group"] == "otr10_authors"
    assert "scale_task" not in made and made["paper"] == "mine"
    assert made["text"] == "Authors' task: " + by_id["otr_score"]["text"]  # "OTR" stays
    survive = variant_claim({"of": "reaches_500_steps", "variant": "authors"}, by_id, variants)
    assert survive["text"].startswith("Authors' task: at the end")
    assert survive["controls"] == ["zero_authors", "bc_authors"]
    assert survive == {  # what the claim said when it was written out in full
        "id": "reaches_500_steps_authors",
        "substitutes": ["zero_authors", "bc_authors", "constant_authors", "true_reward_authors"],
        "text": "Authors' task: at the end of training the OTR agent consistently completes "
                "the 500-step episodes",
        "kind": "survives", "group": "otr10_authors", "threshold": 0.9,
        "controls": ["zero_authors", "bc_authors"], "paper": "always 500 steps (Fig. 5, right)"}
    for claim, message in (({"of": "nope", "variant": "authors"}, "no such claim"),
                           ({"of": "otr_score", "variant": "nope"}, "variant must name"),
                           ({"of": "otr10_std_helps", "variant": "authors"}, "has no group"),
                           ({"of": "otr_beats_constant", "variant": "authors"},
                            "a regime claim has no variant")):
        with pytest.raises(ValueError, match=message):
            variant_claim(claim, {**by_id, "otr10_std_helps": {
                "id": "x", "text": "T", "kind": "greater", "a": "otr10_std", "b": "otr10"},
                "otr_beats_constant": {"id": "y", "regimes": "all"}}, variants)
    path = tmp_path / "claims.toml"
    path.write_text('[[claim]]\nof = "nope"\nvariant = "authors"\n')
    from infra.cli import InputError

    with pytest.raises(InputError, match=f"{path}: claim of 'nope': no such claim"):
        load_claims(path)
