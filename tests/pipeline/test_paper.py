"""The report's generated inputs and the built-report check."""

import re

import pytest

from infra.paths import ROOT
from pipeline.publish import paper_check, paper_inputs
from pipeline.publish.paper_check import REPORT_TEX, named_files, problems, strip_comments
from pipeline.publish.report import latex_escape


def test_entry_defines_a_lookup_value():
    assert paper_inputs.entry("otr10", "mean", "0.812") == (
        r"\expandafter\def\csname val@otr10@mean\endcsname{0.812}")
    with pytest.raises(ValueError):
        paper_inputs.entry("a b", "mean", "1")


def test_number_formats():
    assert paper_inputs.fmt_int(1000000) == "1{,}000{,}000"
    assert paper_inputs.fmt_ci(0.1234, 0.5678) == "[0.123, 0.568]"


def test_claim_values_count_each_verdict():
    claims = [{"id": "a", "verdict": "holds", "ours": 0.5, "ci_low": 0.4, "ci_high": 0.6},
              {"id": "b", "verdict": "inconclusive", "ours": None},
              {"id": "c", "verdict": "holds", "ours": 0.1, "ci_low": 0.0, "ci_high": 0.2}]
    text = "\n".join(paper_inputs.claim_values(claims))
    assert r"val@claims@holds\endcsname{2}" in text
    assert r"val@claims@unsure\endcsname{1}" in text
    assert r"val@claims@fails\endcsname{0}" in text
    assert r"val@b@ours" not in text and r"val@a@ci\endcsname{[0.400, 0.600]}" in text


def test_claims_table_escapes_and_marks_verdicts():
    claims = [{"text": "10 % better & more", "paper": "0.81 ± 0.08", "ours": 0.7,
               "ci_low": 0.6, "ci_high": 0.8, "verdict": "does not hold", "score": 53.21}]
    table = paper_inputs.claims_table(claims)
    assert (r"10 \% better \& more & 0.81 $\pm$ 0.08 & 0.700 [0.600, 0.800] & 53.2 & \fails & -- \\"
            in table)
    marked = {**claims[0], "verdict": "holds", "holm": True, "also": {"bc": "holds",
                                                                    "zero": "does not hold"}}
    assert r"\holds\,\textsuperscript{H} & bc \\" in paper_inputs.claims_table([marked])
    assert r"\begin{longtable}" in table and r"\label{tab:claims}" in table


def test_latex_escape_refuses_unknown_unicode():
    assert latex_escape("ρ − σ") == r"$\rho$ $-$ $\sigma$"
    with pytest.raises(ValueError, match="non-ASCII"):
        latex_escape("5 °C")


def test_named_files_ignores_comments(tmp_path):
    tex = ("\\includegraphics[width=1cm]{a.pdf}\n% \\includegraphics{b.pdf}\n"
           "\\resulttable{t}\\generated{values.tex} 50\\% \\includegraphics{c.pdf}\n")
    names = [p.relative_to(tmp_path).as_posix() for p in named_files(tex, tmp_path)]
    assert names == ["figures/a.pdf", "figures/c.pdf", "tables/t.tex", "paper/values.tex"]


def test_every_file_the_report_includes_is_produced_by_one_stage():
    """Each figure/table the report names is declared by exactly one notebook's `makes`
    (notebooks/inputs.toml), or, for the extended profile's curves, saved by
    pipeline/analysis/curves.py; each generated input is written by
    pipeline/publish/paper_inputs.py."""
    from pipeline.publish.notebook_inputs import outputs

    made: dict[str, list[str]] = {}
    for notebook, names in outputs().items():
        for name in names:
            made.setdefault(name, []).append(notebook)
    curves = (ROOT / "pipeline" / "analysis" / "curves.py").read_text()
    for kind in ("figure", "table"):
        for name in re.findall(rf'save_{kind}\(.*?profile,\s*"(\w+)"', curves, re.S):
            made.setdefault(f"{kind}s/{name}", []).append("pipeline.analysis.curves")
    assert sum(n.startswith("figures/") for n in made) >= 8
    inputs_module = (ROOT / "pipeline/publish/paper_inputs.py").read_text()
    generated = set(re.findall(r'"(\w+\.tex)":', inputs_module))
    generated |= {f"{name}_claims.tex" for name in paper_inputs.LONG_PROFILES}
    for path in named_files(REPORT_TEX.read_text(), ROOT / "results" / "x", every_branch=True):
        kind, name = path.parent.name, path.stem
        if kind == "paper":
            assert path.name in generated, f"report includes paper/{path.name}: no stage writes it"
            continue
        producers = made.get(f"{kind}/{name}", [])
        assert len(producers) == 1, f"report includes {kind}/{name}, made by {producers}"


def test_named_files_need_only_the_branches_whose_file_exists(tmp_path):
    (tmp_path / "here.json").write_text("{}")
    tex = ("\\IfFileExists{here.json}{\\includegraphics{a.pdf}}{}\n"
           "\\IfFileExists{gone.json}{\\generated{b.tex} {\\includegraphics{c.pdf}}}"
           "{\\includegraphics{d.pdf}}\n\\includegraphics{e.pdf}\n")
    kept = paper_check.without_absent_branches(tex, tmp_path)
    assert "b.tex" not in kept and "d.pdf" in kept
    names = [p.name for p in named_files(tex, tmp_path, every_branch=True)]
    assert names == ["a.pdf", "c.pdf", "d.pdf", "e.pdf", "b.tex"]


@pytest.fixture
def built(tmp_path, monkeypatch):
    """A fake profile whose report names one figure, and a clean build folder."""
    results = tmp_path / "results"
    (results / "figures").mkdir(parents=True)
    (results / "figures" / "f.pdf").write_bytes(b"%PDF")
    monkeypatch.setattr(paper_check, "results_dir", lambda profile: results)
    monkeypatch.setattr(paper_check, "ROOT", tmp_path)
    tex = tmp_path / "report.tex"
    tex.write_text("\\includegraphics{f.pdf}\n")
    build = tmp_path / "build"
    build.mkdir()
    (build / "report.pdf").write_bytes(b"%PDF-1.5 ...")
    (build / "report.log").write_text("This is pdfTeX\nOutput written on report.pdf\n")
    return build, tex, results


def test_a_clean_build_has_no_problems(built):
    build, tex, _ = built
    assert problems("x", build, tex) == []


def test_undefined_references_and_missing_figures_are_reported(built):
    build, tex, results = built
    (build / "report.log").write_text(
        "LaTeX Warning: Reference `fig:x' on page 2 undefined on input line 9.\n"
        "LaTeX Warning: Citation `iql' on page 1 undefined on input line 3.\n")
    (results / "figures" / "f.pdf").unlink()
    found = problems("x", build, tex)
    assert "undefined reference fig:x" in found and "undefined citation iql" in found
    assert any("includes results/figures/f.pdf, which does not exist" in f for f in found)


def test_a_failed_build_is_reported(built):
    build, tex, _ = built
    (build / "report.pdf").unlink()
    (build / "report.log").write_text("./paper/report.tex:12: Undefined control sequence.\n")
    found = problems("x", build, tex)
    assert any("was not written" in f for f in found)
    assert any("stopped on an error" in f for f in found)


def test_readme_block_is_replaced_and_checked(tmp_path, monkeypatch):
    from pipeline.publish import readme

    claims = "# Claims (profile `p`)\n\n| claim | verdict |\n|---|---|\n| x | **holds** |\n"
    begin, end = readme.markers("p")
    block = readme.results_block(claims, "p")
    assert block.startswith(begin) and block.endswith(end)
    assert "| x | **holds** |" in block and "# Claims" not in block
    text = f"intro\n{begin}\nSTALE\n{end}\nrest\n"
    new = readme.updated(text, block, "p")
    assert new.startswith("intro\n") and new.endswith("\nrest\n") and "STALE" not in new
    with pytest.raises(ValueError, match="exactly one"):
        readme.updated("no markers", block, "p")
    # a profile judged beside a shorter one shows that table, with the claims linked
    beside = readme.results_block(claims, "p", {"short": "| claim | short |\n|---|---|\n"})
    assert "| claim | short |" in beside and "| x | **holds** |" not in beside
    assert "results/p/claims.md" in beside and "verdicts_against_short.md" in beside
    # the CLI: --check fails on a stale README, passes once rewritten
    results = tmp_path / "results" / "p"
    results.mkdir(parents=True)
    (results / "claims.md").write_text(claims)
    monkeypatch.setattr(readme, "results_dir", lambda profile: results)
    monkeypatch.setattr(readme, "ROOT", tmp_path)
    path = tmp_path / "README.md"
    path.write_text(text)
    args = ["--profile", "p", "--readme", str(path)]
    assert readme.main([*args, "--check"]) == 1
    assert readme.main(args) == 0
    assert readme.main([*args, "--check"]) == 0
    assert readme.main(["--profile", "other", "--readme", str(path), "--if-block"]) == 0
    assert readme.main(["--profile", "other", "--readme", str(path), "--check"]) == 1


def test_iql_speed_values_extrapolate_the_paper_budget(tmp_path):
    import json

    lines = [{"seed": s, "step": step, "wall_s": step / 50} for step in (0, 1000)
             for s in (0, 1)]
    (tmp_path / "results.jsonl").write_text("\n".join(json.dumps(r) for r in lines) + "\n")
    paper = {"budgets": {"headline": {"seeds": "0-9", "steps": 10**6}}}
    values = paper_inputs.iql_speed_values(tmp_path, paper)
    # 2 seeds x 1000 steps in 20 s = 100 seed-steps/s; 10 x 1M / 100 / 3600 = 27.8 h
    assert values == [paper_inputs.entry("iql", "rate", "100"),
                      paper_inputs.entry("iql", "paperhours", "28")]


def test_wrapped_and_multiply_defined_warnings_are_reported(built):
    build, tex, _ = built
    (build / "report.log").write_text(
        "LaTeX Warning: Reference `fig:a-very-long-label-name-that-wraps-the-line' o\n"
        "n page 1 undefined on input line 9.\n"
        "LaTeX Warning: Label `tab:x' multiply defined.\n"
        "LaTeX Warning: There were multiply-defined labels.\n")
    found = problems("x", build, tex)
    assert "undefined reference fig:a-very-long-label-name-that-wraps-the-line" in found
    assert "label tab:x is defined more than once" in found
    assert "LaTeX reports multiply-defined labels" in found


def without_absent_parts(tex: str) -> str:
    """`tex` without the first branch of each \\IfFileExists{path} whose path (from the
    repository root) does not exist: the parts the report leaves out for a profile not run."""
    out, at = [], 0
    for match in re.finditer(r"\\IfFileExists\{([^}]+)\}\{", tex):
        if match.start() < at:
            continue
        out.append(tex[at:match.end()])
        depth, end = 1, match.end()
        while depth:
            depth += {"{": 1, "}": -1}.get(tex[end], 0)
            end += 1
        if (ROOT / match.group(1)).exists():
            out.append(tex[match.end():end])
        at = end
    return "".join(out) + tex[at:]


def test_only_parts_for_missing_files_are_left_out():
    tex = (r"a \val{x}{y} \IfFileExists{README.md}{b {\val{k}{m}}}{} "
           r"\IfFileExists{no/such.json}{c \val{t}{u}}{d} e")
    kept = without_absent_parts(tex)
    assert r"\val{k}{m}" in kept and r"\val{x}{y}" in kept and " e" in kept
    assert r"\val{t}{u}" not in kept and "{d}" in kept


def test_every_value_the_report_uses_is_generated():
    """Each \\val{key}{field} of report.tex is defined in the committed standard inputs,
    except in parts the report leaves out for a profile that has not been run."""
    values = (ROOT / "results" / "standard" / "paper" / "values.tex").read_text()
    defined = set(re.findall(r"csname val@([^@]+)@([^\\]+)\\endcsname", values))
    tex = without_absent_parts(strip_comments(REPORT_TEX.read_text()))  # comments may name \\val
    used = set(re.findall(r"\\val\{([^}]+)\}\{([^}]+)\}", tex))
    assert used and used <= defined, sorted(used - defined)


def test_committed_standard_inputs_match_their_results(capsys):
    assert paper_inputs.main(["--profile", "standard", "--check"]) == 0


def test_paper_inputs_fail_on_one_line_without_results(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(paper_inputs, "results_dir", lambda profile: tmp_path / profile)
    assert paper_inputs.main(["--profile", "standard"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err and "missing results" in err
    assert not (tmp_path / "standard").exists()


def test_the_comparison_stage_writes_the_authors_table_with_the_papers_scores(tmp_path,
                                                                              monkeypatch):
    """pipeline.analysis.comparison (profiles without notebooks, such as table2): the authors' rows,
    the paper's Table 2 number beside ours and on the same score scale."""
    import json

    from pipeline.analysis import comparison
    from pipeline.publish import report

    stored = json.loads((ROOT / "results/stored/standard/summary.json").read_text())
    (tmp_path / "summary.json").write_text(json.dumps(stored))
    monkeypatch.setattr(comparison, "results_dir", lambda profile: tmp_path)
    monkeypatch.setattr(report, "results_dir", lambda profile: tmp_path)
    assert comparison.main(["--profile", "standard", "--task", "authors"]) == 0
    text = (tmp_path / "tables" / "comparison_authors.md").read_text()
    rows = [line for line in text.splitlines() if "authors' task" in line]
    assert rows and all("authors" in r for r in rows)
    otr = next(r for r in rows if r.startswith("| OTR + IQL (10 demos)"))
    assert "0.81 ± 0.08 (250k steps); score 42 if its [0, 1] is return / 500" in otr
    assert comparison.main(["--profile", "standard", "--task", "nope"]) == 1


def test_score_places_are_worded_from_the_number():
    assert paper_inputs.score_place(-3) == "below standing still"
    assert paper_inputs.score_place(41) == "in the lower half of that range"
    assert paper_inputs.score_place(50) == "in the upper half of that range"
    assert paper_inputs.score_place(101) == "above the oracle"


def test_regime_values_count_the_regimes_each_difference_clears():
    from pipeline.analysis.summary_schema import read_summary
    from pipeline.grid.experiments import load_grid

    grid = load_grid()
    summary = read_summary(ROOT / "results" / "standard" / "summary.json")
    values = dict(re.findall(r"val@(regimes-[a-z]+@[a-z]+)\\endcsname\{([^}]*)\}",
                             "\n".join(paper_inputs.regime_values(summary, grid))))
    for key in ("constant", "bc", "true"):
        n = int(values[f"regimes-{key}@n"])
        assert n == len(grid.regimes)
        assert values[f"regimes-{key}@diffs"].count("(") == n
        assert int(values[f"regimes-{key}@above"]) + int(values[f"regimes-{key}@below"]) <= n


def _branch(tex: str, path: str) -> str:
    """The first branch of `\\IfFileExists{path}{...}` in `tex`."""
    start = tex.index(f"\\IfFileExists{{{path}}}{{") + len(f"\\IfFileExists{{{path}}}{{")
    depth, end = 1, start
    while depth:
        depth += {"{": 1, "}": -1}.get(tex[end], 0)
        end += 1
    return tex[start:end - 1]


def test_each_long_profile_section_quotes_only_values_its_snippets_write():
    """Every \\val in a long profile's section of the report (included once its claims
    exist) names a group of that profile with a field group_values writes, one of its
    claims with a field claim_values writes, or its total hours: so a section written
    before its runs (confirm) builds once they are done."""
    from pipeline.analysis.claims import claims_of, load_claims
    from pipeline.grid.experiments import load_grid
    from pipeline.grid.profiles import load_profile

    tex = strip_comments(REPORT_TEX.read_text())
    final = {"mean": 0.5, "std": 0.1, "mean_ci_low": 0.4, "mean_ci_high": 0.6, "iqm": 0.5,
             "n": 2}
    group = {"final": final, "final_step": 10, "final_full_length": 1.0,
             "final_length_mean": 500.0,
             "final_eval": {"per_seed": [0.5, 0.6], "episodes": 100}}
    group_fields = {re.search(r"@([a-z]+)\\endcsname", e).group(1)
                    for e in paper_inputs.group_values("g", group)} | {"hours"}
    claim_fields = {"verdict", "ours", "ci", "score"}
    claims = load_claims()[0]
    for name in paper_inputs.LONG_PROFILES:
        branch = _branch(tex, f"results/{name}/claims.json")
        groups = {g.name for g in load_grid().for_profile(load_profile(name)).groups}
        ids = {c["id"] for c in claims_of(claims, name)}
        for key, field in re.findall(r"\\val\{([^}]+)\}\{([^}]+)\}", branch):
            if key == name:
                assert field == "hours", (name, key, field)
            elif key.startswith(f"{name}-"):
                assert key.removeprefix(f"{name}-") in groups, (name, key)
                assert field in group_fields, (name, key, field)
            elif key.startswith(f"{name}curves-"):
                assert key.removeprefix(f"{name}curves-") in groups, (name, key)
            else:
                assert key in ids and field in claim_fields, (name, key, field)
