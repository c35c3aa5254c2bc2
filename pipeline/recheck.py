"""Regenerate a profile's deterministic stages for real and check them against the stored
summary: `python -m pipeline.recheck --profile standard`.

The datasets (`env collect`, `env subset`) and the OTR labels (`otr label`) are
deterministic, so rerunning their grid stages into a scratch folder (build/recheck/<profile>/)
and comparing the dataset returns and labelling statistics with results/stored/<profile>/
catches a real regression in env/ or otr/ in a few minutes, without training anything. Only
replicate 0 of each collected dataset is rerun (the other replicates run the same code with
other seeds), and replay datasets are left to the smoke profile's check (each trains SAC).
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from collections.abc import Sequence

from infra.cli import InputError, OneLineParser, entry_point
from infra.jsonl import read_json
from infra.paths import ROOT, stored_dir
from pipeline.check import Comparison, load_tolerances
from pipeline.grid import Grid, load_grid, stages
from pipeline.profiles import load_profile
from pipeline.summary import build_summary

DETERMINISTIC_STAGES = ("data-", "subset-", "label-")


def rechecked(grid: Grid, key: str) -> bool:
    """Whether a deterministic stage is rerun: replicate 0 of a collected (not replay) dataset."""
    if not key.startswith(DETERMINISTIC_STAGES):
        return False
    name = key.split("-", 1)[1]
    dataset = next((d for d in grid.datasets if name == d or name.startswith(f"{d}-")), None)
    if dataset is None or grid.datasets[dataset].get("source", "mixture") != "mixture":
        return False
    rest = name[len(dataset):]
    return not re.match(r"-r\d+(-|$)", rest)


def scratch_commands(profile_name: str, scratch: str) -> list[list[str]]:
    """The deterministic stages' commands, writing under `scratch` instead of data/ and
    results/."""
    grid, profile = load_grid(), load_profile(profile_name)
    commands = []
    for stage in stages(grid, profile):
        if not rechecked(grid, stage.key):
            continue
        for line in stage.recipe:
            line = (line.replace(f"data/{profile_name}/", f"{scratch}/data/")
                    .replace(f"results/{profile_name}/", f"{scratch}/results/"))
            words = shlex.split(line)
            if words[:1] == ["$(PY)"]:
                words[0] = sys.executable
            commands.append(words)
    return commands


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.recheck")
    parser.add_argument("--profile", required=True)
    args = parser.parse_args(argv)
    try:
        load_profile(args.profile)
    except KeyError as error:
        raise InputError(error.args[0]) from None
    stored = read_json(stored_dir(args.profile) / "summary.json")
    scratch = f"build/recheck/{args.profile}"
    subprocess.run(["rm", "-rf", scratch], cwd=ROOT, check=True)
    for words in scratch_commands(args.profile, scratch):
        run = subprocess.run(words, cwd=ROOT, capture_output=True, text=True)
        if run.returncode != 0:
            last = (run.stderr.strip().splitlines() or ["no message"])[-1]
            raise InputError(f"{' '.join(words[:4])} ... failed: {last}")
    ours, _ = build_summary(args.profile, results=ROOT / scratch / "results")
    tolerances = load_tolerances()
    c = Comparison()
    for section, tol in (("datasets", tolerances["deterministic"]),
                         ("labelling", tolerances["otr"])):
        if not stored.get(section):
            c.failures.append(f"the stored summary has no {section}")
            continue
        kept = {k: v for k, v in stored[section].items() if k in ours[section]}
        if not kept:
            c.failures.append(f"nothing of {section} was regenerated")
            continue
        c.same_numbers(section, ours[section], kept, tol["rtol"], tol["atol"])
    if c.failures:
        print(f"recheck {args.profile}: {len(c.failures)} value(s) outside tolerance")
        for line in c.failures:
            print(f"  {line}")
        return 1
    print(f"recheck {args.profile}: regenerated datasets and OTR labels match the stored "
          f"summary ({c.compared} numbers)")
    return 0



if __name__ == "__main__":
    sys.exit(main())
