"""LaTeX snippets for paper/report.tex, generated from a profile's results (never typed).

`python -m pipeline.publish.paper_inputs --profile P` writes into results/P/paper/:

* values.tex          -- every number the text quotes, as `\\val{key}{field}` entries
* claims.tex          -- the claims table with the computed verdicts
* profiles.tex        -- the budgets of every profile (profiles.toml)
* iql_settings.tex    -- the IQL hyper-parameters the OTR+IQL run used (its settings.json)
* otr_settings.tex    -- the OTR labelling settings (the labelling sidecar)
* baseline_settings.tex -- the SAC and DDPG hyper-parameters (the runs' summary files)
* <p>_claims.tex      -- the claims table of a long profile p (table2, libraries, confirm), where
                        it has been run

With `--check` it writes nothing and exits 1 if a stored snippet differs from the results.
"""

from __future__ import annotations

import json
import sys
import tomllib
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from infra.atomic import check_texts, save_text
from infra.cli import InputError, OneLineParser, entry_point
from infra.jsonl import read_jsonl
from infra.paths import ROOT, results_dir
from infra.seeds import parse_seed_list
from pipeline.analysis.aggregate import group_score
from pipeline.analysis.claims import read_results
from pipeline.analysis.summary_schema import read_summary
from pipeline.analysis.tables import PAPER_TABLE2, regime_control_differences
from pipeline.grid.experiments import Grid, Group, load_grid
from pipeline.grid.profiles import PROFILES_FILE, load_profile
from pipeline.publish.report import latex_escape, latex_tabular

VERDICT_MACROS = {"holds": r"\holds", "does not hold": r"\fails", "inconclusive": r"\unsure",
                  "not comparable": r"\apart", "equivalent": r"\equivalent"}


def fmt(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


def fmt_int(n: int | float) -> str:
    """12345 -> 12{,}345 (a LaTeX thousands separator)."""
    return f"{int(n):,}".replace(",", "{,}")


def fmt_ci(low: float, high: float, digits: int = 3) -> str:
    return f"[{fmt(low, digits)}, {fmt(high, digits)}]"


def entry(key: str, field: str, value: str) -> str:
    if any(c in key + field for c in "{}\\ "):
        raise ValueError(f"bad value key {key!r}/{field!r}")
    return rf"\expandafter\def\csname val@{key}@{field}\endcsname{{{value}}}"


def group_values(name: str, group: dict) -> list[str]:
    final = group["final"]
    return [
        entry(name, "mean", fmt(final["mean"])),
        entry(name, "std", fmt(final["std"])),
        entry(name, "ci", fmt_ci(final["mean_ci_low"], final["mean_ci_high"])),
        entry(name, "iqm", fmt(final["iqm"])),
        entry(name, "seeds", str(final["n"])),
        entry(name, "steps", fmt_int(group["final_step"])),
        entry(name, "full", fmt(100 * group["final_full_length"], 0)),
        entry(name, "length", fmt(group["final_length_mean"], 0)),
        *held_out_values(name, group),
    ]


def held_out_values(name: str, group: dict) -> list[str]:
    """The finished policies' scores on their held-out final episodes (`final_eval`, where
    the profile has `final_episodes`): mean and std over runs, and the episodes per run."""
    held = group.get("final_eval")
    if held is None:
        return []
    per_run = np.asarray(held["per_seed"], dtype=np.float64)
    return [entry(name, "heldout", fmt(float(per_run.mean()))),
            entry(name, "heldoutstd", fmt(float(per_run.std()))),
            entry(name, "heldoutepisodes", fmt_int(held["episodes"]))]


def claim_values(claims: Sequence[dict], counts_key: str = "claims") -> list[str]:
    """Each claim's verdict, estimate, CI and score under its id, and the verdict counts
    under `counts_key`."""
    lines = []
    counts = {v: 0 for v in VERDICT_MACROS}
    for c in claims:
        counts[c["verdict"]] += 1
        lines.append(entry(c["id"], "verdict", c["verdict"]))
        if c["ours"] is not None:
            lines.append(entry(c["id"], "ours", fmt(c["ours"])))
        if c.get("ci_low") is not None:
            lines.append(entry(c["id"], "ci", fmt_ci(c["ci_low"], c["ci_high"])))
        if c.get("score") is not None:
            lines.append(entry(c["id"], "score", fmt(c["score"], 1)))
    lines += [entry(counts_key, "n", str(len(claims))),
              entry(counts_key, "holds", str(counts["holds"])),
              entry(counts_key, "fails", str(counts["does not hold"])),
              entry(counts_key, "unsure", str(counts["inconclusive"])),
              entry(counts_key, "apart", str(counts["not comparable"])),
              entry(counts_key, "equivalent", str(counts["equivalent"]))]
    return lines


def paper_score_values(summary: dict) -> list[str]:
    """The paper's Table 2 numbers as scores on the authors' task (0 = its zero-action
    group, 100 = SurRoL's oracle), where the summary has both references."""
    lines = []
    for name, value in PAPER_TABLE2.items():
        score = group_score(summary["groups"], value, task="authors")
        if score is not None:
            lines += [entry("paper", f"{name}score", fmt(score, 0)),
                      entry("paper", f"{name}place", score_place(score))]
    return lines


def score_place(score: float) -> str:
    """Where a score lies on the zero-action (0) to oracle (100) range, in words."""
    if score < 0:
        return "below standing still"
    if score > 100:
        return "above the oracle"
    return "in the lower half of that range" if score < 50 else "in the upper half of that range"


def otr_values(name: str, sidecar: dict) -> list[str]:
    corr = sidecar.get("correlation", {})
    lines = [
        entry(name, "time", fmt(sidecar["timing_s"]["label"], 1)),
        entry(name, "episodes", str(sidecar["n_episodes"])),
        entry(name, "experts", str(sidecar["n_experts"])),
        entry(name, "transitions", fmt_int(sidecar["n_transitions"])),
        entry(name, "rmin", fmt(sidecar["rewards"]["min"], 2)),
        entry(name, "rmax", fmt(sidecar["rewards"]["max"], 2)),
    ]
    if corr:
        lines += [entry(name, "pearsonstep", fmt(corr["per_step"]["pearson"], 2)),
                  entry(name, "spearmanep", fmt(corr["per_episode_return"]["spearman"], 2))]
    return lines


def regime_values(summary: dict, grid) -> list[str]:
    """OTR+IQL minus each control on every regime dataset (dataset-seed units), for the
    text: \\val{regimes-<constant|bc|true>}{diffs} lists each difference with its regime,
    {above} and {below} count the regimes whose 95 % CI lies above or below zero, and {n}
    the regimes."""
    by: dict[str, list[tuple[str, float, float | None, float | None]]] = {}
    headline_learner = grid.role("headline").learner  # the text speaks of OTR + IQL
    for c in regime_control_differences(summary, grid):
        if "replicates" not in summary["groups"][c["method"]]:
            continue  # the headline groups on a regime's dataset: training-seed units
        if grid.group(c["method"]).learner != headline_learner:
            continue  # another learner's rows are in the regime tables, not in this text
        kind = grid.labellers[str(grid.group(c["control"]).labeller)].labeller_kind
        by.setdefault(str(kind.control_name), []).append((c["dataset"], *c["difference"]))
    lines = []
    for key, rows in by.items():
        diffs = ", ".join(f"{d:+.3f} ({latex_escape(str(name))})" for name, d, _, _ in rows)
        above = sum(low is not None and low > 0 for _, _, low, _ in rows)
        below = sum(high is not None and high < 0 for _, _, _, high in rows)
        lines += [entry(f"regimes-{key}", "diffs", diffs),
                  entry(f"regimes-{key}", "above", str(above)),
                  entry(f"regimes-{key}", "below", str(below)),
                  entry(f"regimes-{key}", "n", str(len(rows)))]
    return lines


def data_values(experts: dict, unlabeled: dict) -> list[str]:
    u = np.asarray(unlabeled["normalized_returns"])
    e = np.asarray(experts["normalized_returns"])
    q1, q2, q3 = np.quantile(u, [0.25, 0.5, 0.75])
    task = unlabeled["task"]
    return [
        entry("data", "unlabeled", str(len(u))),
        entry("data", "experts", str(len(e))),
        entry("data", "transitions", fmt_int(sum(unlabeled["lengths"]))),
        entry("data", "umin", fmt(u.min(), 2)), entry("data", "umax", fmt(u.max(), 2)),
        entry("data", "uqone", fmt(q1, 2)), entry("data", "umedian", fmt(q2, 2)),
        entry("data", "uqthree", fmt(q3, 2)),
        entry("data", "emin", fmt(e.min(), 3)), entry("data", "emax", fmt(e.max(), 3)),
        entry("data", "emean", fmt(e.mean(), 3)),
        entry("data", "behaviours", str(len(unlabeled["mixture"]))),
        entry("task", "maxsteps", str(task["max_steps"])),
        entry("task", "side", fmt(task["square"]["side"], 2)),
        entry("task", "speed", fmt(task["square"]["speed"], 3)),
        entry("task", "viewlimit", fmt(task["view_limit"], 1)),
        entry("task", "lambda", fmt(task["misorientation_weight"], 1)),
        entry("task", "distractors", str(task["n_distractors"])),
        entry("task", "panrate", fmt(task["pan_tilt_rate"], 3)),
        entry("task", "obsdim", str(len(unlabeled["observation_names"]))),
        entry("expert", "gain", fmt(unlabeled["expert"]["gain"], 1)),
    ]


def profile_values(profile: dict) -> list[str]:
    """The profile's sizes and, per budget B, \\val{profile}{Bseeds|Bsteps|Beveryevery}."""
    lines = [entry("profile", "name", profile["name"])]
    for k in ("unlabeled", "eval_episodes", "expected_minutes"):
        lines.append(entry("profile", k.replace("_", ""), fmt_int(profile[k])))
    for name, b in profile["budgets"].items():
        lines.append(entry("profile", f"{name}seeds", str(b["seeds"])))
        for k in ("steps", "eval_every"):
            if k in b:
                lines.append(entry("profile", f"{name}{k.replace('_', '')}", fmt_int(b[k])))
    return lines


def iql_speed_values(run: Path, paper: dict) -> list[str]:
    """Measured OTR+IQL speed (seed-steps per wall second, evaluations included) and the
    hours the paper profile's IQL budget would take at that speed on the same machine."""
    records = read_jsonl(run / "results.jsonl")
    last = max(records, key=lambda r: r["step"])
    seeds = len({r["seed"] for r in records})
    rate = last["step"] * seeds / last["wall_s"]
    headline = paper["budgets"]["headline"]
    hours = headline["steps"] * len(parse_seed_list(headline["seeds"])) / rate / 3600
    return [entry("iql", "rate", fmt(rate, 0)), entry("iql", "paperhours", fmt(hours, 0))]


def iql_settings(settings: dict) -> dict:
    """Hyper-parameters and run settings of an IQL run's settings.json in one dict (runs of
    the older layout keep them under "config")."""
    if "config" in settings:
        return settings["config"]
    return {**settings["hyperparameters"], **settings["run"]}


def tabular(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A table of LaTeX cells (pipeline.publish.report.latex_tabular: wrapped, never shrunk)."""
    return "\n".join(latex_tabular(list(header), [list(r) for r in rows])) + "\n"


def longtable(header: Sequence[str], rows: Iterable[Sequence[str]], spec: str,
              caption: str, label: str) -> str:
    """A table that breaks across pages at its own size (its header repeated), with its
    caption: for tables too long for one page, which a float would overflow or shrink."""
    head = " & ".join(header) + r" \\"
    lines = [rf"\begin{{longtable}}{{{spec}}}", rf"\caption{{{caption}}}\label{{{label}}}\\",
             r"\toprule", head, r"\midrule", r"\endfirsthead", r"\toprule", head, r"\midrule",
             r"\endhead", r"\bottomrule", r"\endfoot"]
    lines += [" & ".join(row) + r" \\" for row in rows]
    return "\n".join([*lines, r"\end{longtable}"]) + "\n"


CLAIMS_CAPTION = (
    r"The paper's claims against this reproduction (computed verdicts). Intervals are "
    r"95\,\%: $t$ over training seeds (or dataset seeds for the regime groups) for returns "
    r"and differences, Clopper--Pearson over the final evaluation episodes for a full-length "
    r"fraction and over training seeds for ``early''. \textsuperscript{H}: the verdict also "
    r"survives a Holm--Bonferroni correction across all the table's claims at a family-wise "
    r"5\,\%. ``Also passed by'': control groups that pass the same rule when put in the "
    r"claimed method's place.")


def claims_table(claims: Sequence[dict], caption: str = CLAIMS_CAPTION,
                 label: str = "tab:claims") -> str:
    rows = []
    for c in claims:
        ours = "n/a" if c["ours"] is None else fmt(c["ours"])
        if c.get("ci_low") is not None:
            ours += f" {fmt_ci(c['ci_low'], c['ci_high'])}"
        score = "--" if c.get("score") is None else fmt(c["score"], 1)
        holm = {True: r"\,\textsuperscript{H}", False: ""}.get(c.get("holm"), "")
        also = [n for n, v in c.get("also", {}).items() if v == "holds"]
        rows.append([latex_escape(c["text"]), latex_escape(c["paper"]), ours, score,
                     VERDICT_MACROS[c["verdict"]] + holm,
                     latex_escape(", ".join(also)) if also else "--"])
    return longtable(["claim", "paper", "ours [95\\,\\% CI]", "score", "verdict",
                      "also passed by"], rows,
                     r"p{0.22\linewidth}p{0.2\linewidth}p{0.16\linewidth}rlp{0.12\linewidth}",
                     caption, label)


def profiles_table(path: Path = PROFILES_FILE) -> str:
    """Every budget of profiles.toml (a row each, in first-seen order) by profile (a column
    each): seeds x steps (x dataset replicates) / evaluation cadence; -- where a profile
    lacks it."""
    with path.open("rb") as handle:
        profiles = tomllib.load(handle)

    def cell(b: dict | None) -> str:
        if b is None:
            return "--"
        if "steps" not in b:
            return str(b["seeds"])
        text = f"{b['seeds']} $\\times$ {fmt_int(b['steps'])}"
        if b.get("datasets", 1) > 1:
            text += f" $\\times$ {b['datasets']} data"
        return text + f" / {fmt_int(b['eval_every'])}"

    names = list(dict.fromkeys(n for p in profiles.values() for n in p["budgets"]))
    rows = [[f"\\texttt{{{latex_escape(n)}}}", *(cell(p["budgets"].get(n))
                                                for p in profiles.values())] for n in names]
    rows.append(["unlabeled episodes", *(str(p["unlabeled"]) for p in profiles.values())])
    rows.append(["evaluation episodes", *(str(p["eval_episodes"]) for p in profiles.values())])
    rows.append(["expected minutes", *(f"$\\approx${fmt_int(p['expected_minutes'])}"
                                       for p in profiles.values())])
    return tabular(["budget", *profiles], rows)


def _value_text(v: object) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list | tuple):
        return "(" + ", ".join(_value_text(x) for x in v) + ")"
    return latex_escape(str(v))


def settings_table(settings: dict, keys: Sequence[str]) -> str:
    rows = [[latex_escape(k), _value_text(settings[k])] for k in keys if k in settings]
    return tabular(["setting", "value"], rows)


IQL_KEYS = ("hidden_dims", "init_gain", "actor_lr", "value_lr", "critic_lr", "batch_size",
            "discount", "tau", "expectile", "temperature", "max_weight", "reward_scale",
            "log_std_min", "log_std_max", "steps", "eval_every", "eval_episodes")
OTR_KEYS = ("cost", "epsilon", "iterations", "alpha", "beta", "use_actions", "standardize",
            "dtype")
BASELINE_KEYS = ("net_arch", "activation", "learning_rate", "batch_size", "buffer_size",
                 "learning_starts", "gamma", "tau", "train_freq", "gradient_steps", "n_critics",
                 "ent_coef", "target_entropy", "action_noise_sigma")


def default_online_groups(grid: Grid, profile: dict) -> list[Group]:
    """The profile's online groups on the headline's task with the learner's own defaults
    (no `hyperparameters`): the configuration the settings table shows."""
    task = grid.role("headline").task
    return [g for g in grid.for_profile(profile).groups
            if g.learner_kind.learns_online and g.task == task and not g.hyperparameters]


def baseline_table(res: Path, groups: Sequence[Group]) -> str:
    """The hyper-parameters each of `groups` ran with (its first run's summary file)."""
    columns = {}
    for g in groups:
        runs = res / g.run_dir
        files = sorted(runs.glob("seed*.summary.json"))
        if not files:
            raise FileNotFoundError(f"no {g.name} run summaries under {runs}")
        settings = json.loads(files[0].read_text())["settings"]
        column = dict(settings["hyperparameters"])
        steps = settings["run"]["steps"]
        if column.get("buffer_size", 0) > steps:  # baselines/config.py caps it
            column["buffer_size"] = f"{column['buffer_size']} (capped at {steps})"
        columns[g.learner.upper()] = column
    rows = []
    for k in BASELINE_KEYS:
        if any(k in c for c in columns.values()):
            rows.append([latex_escape(k)] + [_value_text(c[k]) if k in c else "--"
                                             for c in columns.values()])
    return tabular(["setting", *columns], rows)


TASK_MODES_FILE = ROOT / "results" / "task_modes" / "trivial.json"  # `make task-modes`
CURVES_FILE = ROOT / "results" / "extended" / "tables" / "curves.json"  # PROFILE=extended
TABLE2 = "table2"  # the profile at the paper's Table 2 budget, run in sittings


def curves_values(path: Path = CURVES_FILE, prefix: str = "curves") -> list[str]:
    """Per group of a long profile's curves (pipeline/analysis/curves.py), read at the standard
    budget: \\val{<prefix>-<group>}{atstd|last|laststep|change|peak|peakstep|verdict|n}; none
    when that profile has not been run."""
    if not path.is_file():
        return []
    lines = []
    for row in json.loads(path.read_text())["rows"]:
        key = f"{prefix}-{row['group']}"
        change = row["change"]
        ci = "" if change[1] is None else " " + fmt_ci(change[1], change[2])
        lines += [entry(key, "atstd", fmt(row["at_short"][0])),
                  entry(key, "last", fmt(row["last"][0])),
                  entry(key, "laststep", fmt_int(row["last_step"])),
                  entry(key, "change", f"{change[0]:+.3f}{ci}"),
                  entry(key, "peak", fmt(row["peak"][0])),
                  entry(key, "peakstep", fmt_int(row["peak"][1])),
                  entry(key, "verdict", row["verdict"]),
                  entry(key, "n", str(row["n"]))]
    return lines


LONG_PROFILES = {  # profiles run in sittings whose results the report includes where run
    TABLE2: (r"The claims of the \texttt{table2} profile (the authors' task at the paper's "
             r"Table~2 budget), judged by the rules committed before its runs."),
    "libraries": (r"The claim of the \texttt{libraries} profile (SAC as DEX configures it, on "
                  r"sbx and on stable-baselines3, five training seeds each), judged by the rule "
                  r"committed before its runs. The two libraries' runs share seed numbers, not "
                  r"random streams, so their difference is Welch's, not paired."),
    "confirm": (r"The confirmatory claims of the \texttt{confirm} profile (the authors' task: "
                r"ten fresh training seeds a group at the paper's Table~2 budget, SAC and DDPG "
                r"on sbx as DEX configures them, and the low-data regime's five dataset "
                r"replicates), judged by the rules committed before any of its runs: each "
                r"unit's mean over its last five evaluations, Welch's $t$ between different "
                r"learners, paired $t$ only where units share seed, data and evaluation "
                r"episodes, the exact rank test and the held-out final evaluation in the "
                r"notes."),
}
LONG_CAPTION_RULES = (
    r" Intervals are 95\,\%: $t$ over training seeds (paired by seed where both groups share "
    r"them) for returns and differences, Clopper--Pearson over the final "
    r"evaluation episodes for a full-length fraction. \textsuperscript{H}: the verdict also "
    r"survives a Holm--Bonferroni correction across this table's claims. ``Also passed by'': "
    r"control groups that pass the same rule in the claimed method's place.")


def long_profile_snippets(name: str, res: Path) -> tuple[list[str], dict[str, str]]:
    """A long profile's values (`<name>-<group>` for its groups, with `hours`: the wall-clock
    its runs' records add up to, and `<name>`{hours} for all; its claims under their ids with
    counts under `claims-<name>`, `<name>curves-<group>` for its curves read at the standard
    budget) and its claims table `<name>_claims.tex`; nothing where it has not been run."""
    if not (res / "claims.json").is_file():
        return [], {}
    summary = read_summary(res / "summary.json")
    claims = read_results(name)
    values = []
    for group in sorted(summary["groups"]):
        values += group_values(f"{name}-{group}", summary["groups"][group])
    timing = res / "timing.json"
    if timing.is_file():
        walls = {g: sum(per_seed.values()) for g, per_seed in
                 json.loads(timing.read_text())["wall_s_per_seed"].items()}
        values += [entry(f"{name}-{g}", "hours", fmt(w / 3600, 1)) for g, w in walls.items()
                   if g in summary["groups"]]
        values.append(entry(name, "hours", fmt(sum(walls.values()) / 3600, 1)))
    values += claim_values(claims, counts_key=f"claims-{name}")
    values += curves_values(res / "tables" / "curves.json", prefix=f"{name}curves")
    table = claims_table(claims, LONG_PROFILES[name] + LONG_CAPTION_RULES, f"tab:claims-{name}")
    return values, {f"{name}_claims.tex": table}


def task_modes_table(path: Path = TASK_MODES_FILE) -> str:
    """The trivial-policy statistics of every task mode (`python -m env trivial`)."""
    table = json.loads(Path(path).read_text())
    rows = []
    for name, mode in table["modes"].items():
        own = mode["task"]["reward"]
        other = "surrol" if own == "paper" else "paper"
        for policy, st in mode["policies"].items():
            rows.append([latex_escape(name), policy,
                         f"{fmt(st[f'{own}_mean'])} $\\pm$ {fmt(st[f'{own}_std'])} ({own})",
                         f"{fmt(st[f'{other}_mean'])} ({other})", fmt(st["full_length"], 2),
                         f"{st['mean_length']:.0f}"])
    return tabular(["mode", "policy", "return (own scale)", "other scale", "full length",
                    "length"], rows)


def snippet_files(profile_name: str) -> dict[Path, str]:
    """Every snippet of `profile_name`: its path under results/<profile>/paper/ -> its text."""
    out = results_dir(profile_name) / "paper"
    return {out / name: text for name, text in snippets(profile_name).items()}


def snippets(profile_name: str) -> dict[str, str]:
    """Every snippet of `profile_name`: file name -> LaTeX text."""
    res = results_dir(profile_name)
    grid = load_grid()
    headline, one_demo = grid.role("headline"), grid.role("one_demo")
    labels = res / "labels" / str(headline.dataset)
    data = res / "datasets" / str(headline.dataset)
    run = res / headline.run_dir
    needed = [res / "summary.json", res / "claims.json", labels / f"{headline.labeller}.json",
              res / "labels" / str(one_demo.dataset) / f"{one_demo.labeller}.json",
              data / "experts.json", data / "unlabeled.json", run / "settings.json"]
    missing = [str(p) for p in needed if not p.exists()]
    if missing:
        raise FileNotFoundError(f"missing results (run make reproduce first): {missing[0]}")
    summary = read_summary(res / "summary.json")
    claims = read_results(profile_name)
    otr10 = json.loads(needed[2].read_text())  # the headline's labels (10 demos)
    otr1 = json.loads(needed[3].read_text())  # the one-demonstration labels
    experts = json.loads((data / "experts.json").read_text())
    unlabeled = json.loads((data / "unlabeled.json").read_text())
    iql_run = json.loads((run / "settings.json").read_text())

    values = [f"% generated by pipeline/publish/paper_inputs.py from results/{profile_name}/"]
    for name in sorted(summary["groups"]):
        values += group_values(name, summary["groups"][name])
    values += claim_values(claims)
    values += paper_score_values(summary)
    values += otr_values("otrten", otr10) + otr_values("otrone", otr1)
    values += data_values(experts, unlabeled)
    values += regime_values(summary, grid)
    values += profile_values(load_profile(profile_name))
    values.append(entry("iql", "transitions", fmt_int(iql_run["n_transitions"])))
    values += iql_speed_values(run, load_profile("paper"))
    values += curves_values()
    long_files: dict[str, str] = {}
    for name in LONG_PROFILES:
        long_values, files = long_profile_snippets(name, results_dir(name))
        values += long_values
        long_files.update(files)

    return {**long_files,
        "values.tex": "\n".join(values) + "\n",
        "claims.tex": claims_table(claims),
        "profiles.tex": profiles_table(),
        "iql_settings.tex": settings_table(iql_settings(iql_run), IQL_KEYS),
        "otr_settings.tex": settings_table(otr10["config"], OTR_KEYS),
        "baseline_settings.tex": baseline_table(
            res, default_online_groups(grid, load_profile(profile_name))),
        "task_modes.tex": task_modes_table(),
    }


@entry_point
def main(argv: list[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.publish.paper_inputs")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a stored snippet differs")
    args = parser.parse_args(argv)
    try:
        files = snippet_files(args.profile)
        if args.check:
            check_texts(files, f"python -m pipeline.publish.paper_inputs --profile {args.profile}")
            print(f"results/{args.profile}/paper/: every snippet matches the results")
            return 0
        for path, text in files.items():
            save_text(path, text)
        paths = list(files)
    except KeyError as exc:
        raise InputError(f"a results file of {args.profile} lacks the field {exc}") from None
    except (OSError, ValueError, ZeroDivisionError) as exc:  # JSONDecodeError is a ValueError
        if isinstance(exc, InputError):
            raise
        raise InputError(f"cannot build the report inputs of {args.profile}: {exc}") from None
    print(f"wrote {len(paths)} LaTeX inputs to {paths[0].parent}")
    return 0



if __name__ == "__main__":
    sys.exit(main())
