"""Check a profile's committed run folders against today's code without training:
`python -m pipeline.run.verify_runs --profile table2` (in `make test` for the resumable profile).

For every run of the profile that has a folder, its learner's own check (`iql train
--check`, `baselines train <method> --check`, with the run's full-budget command) confirms
that the folder holds that run (the settings today's command gives) and that its records
are what its checkpoint or summary says it wrote. A change of code or declaration that
would make a later sitting refuse, or silently restart, a committed run fails here first.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

from infra.cli import InputError, OneLineParser, bounded_int, entry_point
from infra.machine import usable_cores
from infra.paths import ROOT
from pipeline.grid.experiments import GridError, load_grid
from pipeline.grid.profiles import load_profile
from pipeline.grid.stage_spec import StageSpec
from pipeline.grid.stages import stages


def runs_to_verify(profile_name: str) -> list[StageSpec]:
    """The full-budget run stage of every trained run with a folder on disk (references,
    evaluated once, have no training state to check)."""
    out = []
    for s in stages(load_grid(), load_profile(profile_name)):
        if s.kind == "run" and s.stop_at is None and not s.once and s.run_dir \
                and (ROOT / s.run_dir).is_dir():
            out.append(s)
    return out


def verify(spec: StageSpec) -> tuple[str, int, str]:
    """(stage key, exit status, the check's last line)."""
    run = subprocess.run([sys.executable, *spec.argv, "--check"], cwd=ROOT,
                         capture_output=True, text=True)
    text = (run.stderr if run.returncode else run.stdout).strip().splitlines()
    return spec.key, run.returncode, text[-1] if text else "no output"


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.run.verify_runs")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--jobs", type=bounded_int(1, 64, "--jobs"), default=usable_cores(),
                        help="checks run at once (default: the usable cores)")
    args = parser.parse_args(argv)
    try:
        todo = runs_to_verify(args.profile)
    except KeyError as error:
        raise InputError(error.args[0]) from None
    except GridError as error:
        raise InputError(str(error)) from None
    with ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(verify, todo))
    failed = [r for r in results if r[1] != 0]
    for key, _, line in failed:
        print(f"error: {key}: {line}", file=sys.stderr)
    if failed:
        return 1
    print(f"verify_runs {args.profile}: {len(results)} run folder(s) hold the runs today's "
          "commands describe, with the records their checkpoints and summaries name")
    return 0


if __name__ == "__main__":
    sys.exit(main())
