"""The shape of a summary.json (pipeline.analysis.summary writes it), checked where one is read:
`read_summary(path)` returns the summary or raises one InputError naming the file and the
first key that is missing or of the wrong type (a null, a string where a number belongs),
so no tool that reads a summary ends in a TypeError or KeyError traceback, or the first
derived number (final scores, curve means and IQMs, lengths) that its per-seed values
contradict, so no claim is computed from a hand-edited statistic."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from infra.cli import InputError
from infra.jsonl import non_finite_fields, read_json
from pipeline.grid.kinds import LEARNER_KINDS

Check = Callable[[object], bool]


def _number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(
        value)


def _integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _optional_number(value: object) -> bool:
    return value is None or _number(value)


def _list_of(check: Check) -> Check:
    return lambda value: isinstance(value, list) and all(check(v) for v in value)


def _optional_str(value: object) -> bool:
    return value is None or isinstance(value, str)


TOP = {"profile": lambda v: isinstance(v, str), "groups": lambda v: isinstance(v, dict),
       "missing": _list_of(lambda v: isinstance(v, str)),
       "labelling": lambda v: isinstance(v, dict), "datasets": lambda v: isinstance(v, dict),
       "dataset_lengths": lambda v: isinstance(v, dict)}
GROUP = {"label": lambda v: isinstance(v, str), "dir": lambda v: isinstance(v, str),
         "kind": lambda v: v in LEARNER_KINDS, "learner": _optional_str,
         "dataset": _optional_str, "labeller": _optional_str, "task": _optional_str,
         "seeds": _list_of(_integer), "episodes_per_evaluation": _integer,
         "final_step": _integer, "final_per_seed": _list_of(_number),
         "final": lambda v: isinstance(v, dict), "final_full_length": _number,
         "final_full_length_per_seed": _list_of(_number), "final_length_mean": _number,
         "curve": lambda v: isinstance(v, dict), "curve_per_seed": _list_of(_list_of(_number))}
FINAL = {"n": _integer, "mean": _number, "std": _number, "iqm": _number,
         "mean_ci_low": _optional_number, "mean_ci_high": _optional_number,
         "iqm_ci_low": _optional_number, "iqm_ci_high": _optional_number}
CURVE = {"steps": _list_of(_integer), "mean": _list_of(_number), "std": _list_of(_number),
         "iqm": _list_of(_number), "length_mean": _list_of(_number),
         "length_std": _list_of(_number)}
WHAT = {"profile": "a string", "label": "a string", "dir": "a string", "kind":
        " or ".join(LEARNER_KINDS), "groups": "a table", "final": "a table",
        "curve": "a table", "labelling": "a table", "datasets": "a table",
        "dataset_lengths": "a table"}


def _check(table: object, fields: dict[str, Check], where: str, path: Path) -> None:
    if not isinstance(table, dict):
        raise InputError(f"{path}: {where or 'the summary'} must be a JSON object")
    for key, ok in fields.items():
        name = f"{where}.{key}" if where else key
        if key not in table:
            raise InputError(f"{path}: {name} is missing")
        if not ok(table[key]):
            if non_finite_fields(table[key]):
                raise InputError(f"{path}: {name} holds NaN or an infinite value")
            what = WHAT.get(key, "numbers" if key.endswith(("seed", "steps", "per_seed"))
                            else "a number or list of the kind pipeline.analysis.summary writes")
            raise InputError(f"{path}: {name} must be {what}, got {str(table[key])[:40]!r}")


OPTIONAL_TOP = ("incomplete",)
# A group's one-off final evaluation (profiles with final_episodes): per run, the mean
# normalised return and the full-length fraction over its final episodes.
FINAL_EVAL = {"episodes": _integer, "step": _integer, "per_seed": _list_of(_number),
              "full_length_per_seed": _list_of(_number)}


def _mean(values: list[float]) -> float:
    return math.fsum(values) / len(values)


def _iqm(values: list[float]) -> float:
    """The 25 %-trimmed mean, as scipy.stats.trim_mean(values, 0.25) computes it."""
    ordered = sorted(values)
    cut = int(0.25 * len(ordered))
    return _mean(ordered[cut:len(ordered) - cut])


def _agrees(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _derived_disagree(group: dict) -> str | None:
    """The first derived field of a group summary that its per-seed values contradict (as
    pipeline.analysis.aggregate derives them), or None."""
    seeds, rows = group["seeds"], group["curve_per_seed"]
    if len(group["final_per_seed"]) != len(seeds):
        return "final_per_seed must hold one value per seed"
    if any(not _agrees(f, row[-1]) for f, row in zip(group["final_per_seed"], rows,
                                                     strict=True)):
        return "final_per_seed differs from the last value of curve_per_seed"
    columns = [list(column) for column in zip(*rows, strict=True)]
    curve = group["curve"]
    for key, statistic in (("mean", _mean), ("iqm", _iqm)):
        if any(not _agrees(statistic(c), v) for c, v in zip(columns, curve[key], strict=True)):
            return f"curve.{key} differs from the {key} of curve_per_seed"
    if not _agrees(group["final_length_mean"], curve["length_mean"][-1]):
        return "final_length_mean differs from the last curve.length_mean"
    full = group["final_full_length_per_seed"]
    if len(full) != len(seeds) or not _agrees(group["final_full_length"], _mean(full)):
        return "final_full_length differs from the mean of final_full_length_per_seed"
    units = group["final_per_seed"]
    if "replicates" in group:
        reps = group["replicates"]
        if not (isinstance(reps, list) and len(reps) == len(seeds)):
            return "replicates must hold one replicate per seed"
        units = [_mean([f for f, r in zip(group["final_per_seed"], reps, strict=True)
                        if r == rep]) for rep in sorted(set(reps))]
        per_dataset = group.get("final_per_dataset")
        if not (isinstance(per_dataset, list) and len(per_dataset) == len(units)
                and all(_agrees(a, b) for a, b in zip(units, per_dataset, strict=True))):
            return "final_per_dataset differs from the replicates' means of final_per_seed"
    final = group["final"]
    if final["n"] != len(units) or not _agrees(final["mean"], _mean(units)) or not _agrees(
            final["iqm"], _iqm(units)):
        return "final (n, mean, iqm) differs from its units (final_per_seed or per dataset)"
    return None


def validate_summary(summary: object, path: Path) -> dict:
    """`summary` if it has the shape pipeline.analysis.summary writes; InputError naming `path` and
    the first offending key (or a top-level section it does not write) otherwise."""
    _check(summary, TOP, "", path)
    assert isinstance(summary, dict)
    extra = [k for k in summary if k not in TOP and k not in OPTIONAL_TOP]
    if extra:
        raise InputError(f"{path}: unknown section {extra[0]!r} (a summary holds "
                         f"{', '.join(TOP)})")
    for name, group in summary["groups"].items():
        where = f"groups.{name}"
        _check(group, GROUP, where, path)
        _check(group["final"], FINAL, f"{where}.final", path)
        _check(group["curve"], CURVE, f"{where}.curve", path)
        steps = len(group["curve"]["steps"])
        short = [k for k in CURVE if k != "steps" and len(group["curve"][k]) != steps]
        if short:
            raise InputError(f"{path}: {where}.curve.{short[0]} must hold one value per "
                             f"evaluation step ({steps})")
        if not steps or any(len(row) != steps for row in group["curve_per_seed"]):
            raise InputError(f"{path}: {where}.curve_per_seed rows must each hold one value "
                             f"per evaluation step ({steps})")
        if len(group["curve_per_seed"]) != len(group["seeds"]):
            raise InputError(f"{path}: {where}: {len(group['curve_per_seed'])} curves for "
                             f"{len(group['seeds'])} seeds")
        wrong = _derived_disagree(group)
        if wrong is not None:
            raise InputError(f"{path}: {where}: {wrong}")
        if "final_eval" in group:
            _check(group["final_eval"], FINAL_EVAL, f"{where}.final_eval", path)
            for key in ("per_seed", "full_length_per_seed"):
                if len(group["final_eval"][key]) != len(group["seeds"]):
                    raise InputError(f"{path}: {where}.final_eval.{key} must hold one value "
                                     f"per seed ({len(group['seeds'])})")
    return summary


def read_summary(path: str | Path) -> dict:
    """The summary.json at `path`, validated (`validate_summary`)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path} does not exist (run make reproduce for its profile)")
    return validate_summary(read_json(path), path)
