"""Claims of a long profile paired with the short profile's claim of the same rule."""

import pytest

from pipeline.analysis.verdict_change import pair_rows, signature, table_rows

SHORT_RULES = [
    {"id": "vs_short", "kind": "greater", "a": "otr", "b": "sac", "text": "OTR above SAC"},
    {"id": "band_short", "kind": "band", "group": "otr", "paper_value": 0.81, "tolerance": 0.08,
     "text": "about 0.81"},
]
LONG_RULES = [
    {"id": "vs_long", "kind": "greater", "a": "otr", "b": "sac", "text": "long: OTR above SAC"},
    {"id": "band_long", "kind": "band", "group": "otr", "paper_value": 0.81, "tolerance": 0.1,
     "text": "long: about 0.81"},
    {"id": "new_long", "kind": "greater", "a": "otr", "b": "constant", "text": "long: new"},
]


def _result(cid, verdict, ours=0.1, ci=(0.0, 0.2)):
    return {"id": cid, "text": cid, "verdict": verdict, "ours": ours, "ci_low": ci[0],
            "ci_high": ci[1]}


def test_claims_are_paired_by_rule_not_by_name():
    short = [_result("vs_short", "inconclusive"), _result("band_short", "does not hold")]
    long = [_result("vs_long", "holds"), _result("band_long", "does not hold"),
            _result("new_long", "holds")]
    rows = pair_rows(LONG_RULES, long, SHORT_RULES, short)
    assert [r["short_id"] for r in rows] == ["vs_short", None, None]  # other tolerance
    assert [r["changed"] for r in rows] == [True, None, None]
    cells = table_rows(rows)
    assert cells[0][1:] == ["0.100 [0.000, 0.200]", "inconclusive", "0.100 [0.000, 0.200]",
                            "holds", "yes", ""]
    assert cells[2][1:3] == ["--", "--"] and cells[2][-2] == "--"


def test_a_rule_with_other_controls_is_paired_with_a_note():
    short_rule = {"id": "s", "kind": "survives", "group": "otr", "threshold": 0.9,
                  "controls": ["zero", "bc"]}
    long_rule = {**short_rule, "id": "l", "controls": ["zero", "constant"]}
    rows = pair_rows([long_rule], [_result("l", "holds")], [short_rule],
                     [_result("s", "holds")])
    assert rows[0]["short_id"] == "s" and rows[0]["changed"] is False
    assert rows[0]["note"] == "controls differ: zero, bc vs zero, constant"


def test_an_unchanged_verdict_reads_no_and_a_missing_estimate_reads_dashes():
    rows = pair_rows(LONG_RULES[:1], [_result("vs_long", "holds", ours=None)],
                     SHORT_RULES[:1], [_result("vs_short", "holds")])
    assert rows[0]["changed"] is False
    assert table_rows(rows)[0][3] == "--" and table_rows(rows)[0][-2] == "no"


def test_a_result_without_a_declared_claim_is_refused():
    with pytest.raises(ValueError, match="ghost"):
        pair_rows(LONG_RULES, [_result("ghost", "holds")], SHORT_RULES, [])


def test_the_signature_ignores_id_and_text():
    assert signature(SHORT_RULES[0]) == signature(LONG_RULES[0])
    assert signature(SHORT_RULES[1]) != signature(LONG_RULES[1])
