"""Run a profile's dataset, label and run stages as Ray tasks, on one machine or a cluster:
`python -m pipeline.run.launch --profile P [--address ADDR] [--seeds-per-task K]`.

The tasks are the resolved stages of pipeline.grid.stages, the specs make runs, so they write
the same files: datasets, labels, run folders and the untracked stamps that tell `make` a
stage is done. Each task runs `python -m pipeline.run.stage --if-stale <spec>` (make's
freshness rule, the stage's own bookkeeping and resume) once the tasks that make its
inputs have finished. With --seeds-per-task K, a group's seeds are split into chunks of K,
each trained into runs/<group>/seeds-a-b/ (pipeline.grid.stages.run_stage; the summary merges
the chunk folders), whose specs are written beside the profile's. Each task declares its
resources (CPUs; a GPU fraction for the offline learners when the cluster has GPUs) and is
retried up to --max-retries times when its process dies, resuming from the run's
checkpoint. Aggregation, notebooks, claims and the check stay make stages: run
`make reproduce PROFILE=P` afterwards.

Ray is an optional dependency (`make setup-ray`); --dry-run lists the tasks without it.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from infra.cli import InputError, OneLineParser, UsageError, entry_point
from infra.machine import usable_cores
from infra.paths import ROOT
from pipeline.grid.experiments import Grid, GridError, load_grid
from pipeline.grid.kinds import processes
from pipeline.grid.profiles import load_profile
from pipeline.grid.stage_spec import StageSpec
from pipeline.grid.stages import run_stage, seed_chunks, stages, stamp
from pipeline.run.makefile import spec_file, write_makefile, write_specs
from pipeline.run.stage import REPLICATE_DIR, is_fresh
from pipeline.run.stage_graph import stage_needs, stale_keys, with_prerequisites

KILLED = {-signal.SIGKILL, -signal.SIGTERM, 128 + signal.SIGKILL, 128 + signal.SIGTERM}


@dataclass(frozen=True)
class Task:
    """One Ray task: a stage, what it needs first and what it asks the scheduler for."""

    stage: StageSpec
    needs: tuple[str, ...]  # keys of the tasks that make its prerequisites
    cpus: float
    gpus: float
    group: str | None = None  # the group of a run stage
    unit: str | None = None  # a chunk's whole run stage: its stamp name (group or group-d<r>)
    unit_dir: str | None = None  # and its run folder
    replicate: int | None = None
    whole: StageSpec | None = None  # a chunk's whole run stage, as make runs it

    @property
    def key(self) -> str:
        return self.stage.key

    @property
    def chunked(self) -> bool:
        return self.unit is not None


def plan(grid: Grid, profile: dict, seeds_per_task: int = 0, gpu_per_task: float = 0.0,
         max_cpus: int = 1, groups: Sequence[str] | None = None) -> list[Task]:
    """The tasks of `profile`, dependencies first. Offline groups ask for one CPU and
    `gpu_per_task` GPUs, online ones one CPU per seed they train (at most `max_cpus`, the
    largest machine's), the rest one CPU. With `seeds_per_task` > 0, offline and online
    groups with more seeds than that are split into seed chunks. With `groups`, only those
    groups' run stages and the stages that make their inputs."""
    tasks: list[Task] = []

    def add(stage: StageSpec, cpus: float, gpus: float, **where: object) -> None:
        tasks.append(Task(stage, (), cpus, gpus, **where))  # type: ignore[arg-type]

    for stage in stages(grid, profile):
        if stage.group is None:
            add(stage, 1, 0)
            continue
        g, r = grid.group(stage.group), stage.replicate
        seeds = list(stage.seeds)
        # a resumable profile's budgets cut its runs into stages already: kept as they are
        chunks = (seed_chunks(seeds, seeds_per_task) if seeds_per_task and not stage.chunk
                  and stage.stop_at is None and g.learner_kind.trains else [seeds])
        for chunk in chunks:
            where: dict[str, object] = {"group": g.name}
            one = stage
            if len(chunks) > 1:
                one = run_stage(grid, profile, g, r, chunk)
                unit_dir = f"results/{profile['name']}/{g.run_dir}" + (
                    "" if r is None else f"/d{r}")
                where |= {"unit": stage.key.removeprefix("run-"), "unit_dir": unit_dir,
                          "replicate": r, "whole": stage}
            kind = g.learner_kind
            add(one, min(processes(kind, len(chunk)), max_cpus),
                gpu_per_task if kind.accelerated else 0, **where)
    needs = stage_needs(t.stage for t in tasks)
    tasks = [dataclasses.replace(t, needs=needs[t.key]) for t in tasks]
    return tasks if groups is None else only_groups(tasks, grid, profile, groups)


def only_groups(tasks: Sequence[Task], grid: Grid, profile: dict,
                groups: Sequence[str]) -> list[Task]:
    """The tasks of `groups` and, transitively, the tasks they need, in their order."""
    names = {g.name for g in grid.for_profile(profile).groups}
    unknown = [g for g in groups if g not in names]
    if unknown or not groups:
        raise GridError(f"profile {profile['name']!r} has no group {', '.join(unknown)}"
                        if unknown else "--groups names no group")
    wanted = with_prerequisites((t.key for t in tasks if t.group in groups),
                                {t.key: t.needs for t in tasks})
    return [t for t in tasks if t.key in wanted]


def write_launch_files(profile: str, tasks: Sequence[Task]) -> None:
    """The profile's make rules and specs (as make writes them), plus the specs of the
    chunk stages beside them."""
    write_makefile(profile, ROOT / f"build/grid/{profile}.mk")
    write_specs(ROOT / f"build/grid/{profile}", [t.stage for t in tasks if t.chunked])


def stage_argv(profile: str, key: str) -> list[str]:
    """The command of one task: its stage spec, run unless make would find it fresh."""
    return [sys.executable, "-m", "pipeline.run.stage", "--if-stale", spec_file(profile, key)]


def stale_tasks(profile: str, tasks: Sequence[Task]) -> set[str]:
    """Keys of the tasks make would run: a stage not fresh, or one after a stale stage."""
    by_key = {t.key: t for t in tasks}
    return stale_keys(list(by_key), {t.key: t.needs for t in tasks},
                      lambda key: is_fresh(by_key[key].stage, spec_file(profile, key)))


def prepare_chunked_unit(profile: dict, chunk_tasks: Sequence[Task], stale: set[str]) -> bool:
    """Before the chunks of one run stage run: False if that whole stage is fresh and none
    of the stages it needs is stale (nothing to do); otherwise its run folder is emptied
    (for a dataset replicate, with what a single-dataset run of the group left, as the
    stage itself does) unless its chunks, the same ones, were started or finished in this
    checkout, which then resume."""
    p = profile["name"]
    first = chunk_tasks[0]
    whole = stamp(p, first.unit or "")
    assert first.whole is not None
    needs_stale = any(n in stale for t in chunk_tasks for n in t.needs)
    if not needs_stale and is_fresh(first.whole, spec_file(p, first.whole.key)):
        return False
    chunk_dir = ROOT / whole
    mine = {Path(t.stage.targets[0]).name.removesuffix(".done") for t in chunk_tasks}
    found = ({f.name.removesuffix(".done").removesuffix(".started")
              for f in chunk_dir.iterdir()} if chunk_dir.is_dir() else set())
    if not found or not found <= mine:  # a run of make's, another chunking, or nothing
        shutil.rmtree(ROOT / (first.unit_dir or ""), ignore_errors=True)
        shutil.rmtree(chunk_dir, ignore_errors=True)
        if first.replicate is not None:
            group_dir = ROOT / f"results/{p}/runs/{first.group}"
            for entry in group_dir.iterdir() if group_dir.is_dir() else ():
                if not REPLICATE_DIR.fullmatch(entry.name):
                    shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
    (ROOT / f"{whole}.started").unlink(missing_ok=True)
    return True


def finish_chunked_unit(profile: str, unit: str) -> None:
    """Every chunk of a run stage is done: the stage's make stamp says so too."""
    done = ROOT / f"{stamp(profile, unit)}.done"
    done.parent.mkdir(parents=True, exist_ok=True)
    done.touch()


def task_env(gpu: bool) -> dict[str, str]:
    """The environment of a task's stage: no parent make's jobserver; JAX allocates GPU
    memory as it needs it (tasks share a GPU) and stays on the CPU without a GPU."""
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    env["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
    if not gpu:
        env["JAX_PLATFORMS"] = "cpu"
    return env


class StageKilled(RuntimeError):
    """A stage's process was killed (retried by Ray)."""


class StageFailed(RuntimeError):
    """A stage exited with an error (not retried: it would fail again)."""


def execute(key: str, argv: Sequence[str], log: str, gpu: bool, *needed: object) -> str:
    """Run one stage's command (the body of a Ray task; `needed` are the results of the
    tasks it waits for). Appends its output to `log`."""
    path = ROOT / log
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("ab") as out:
        out.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(argv)}\n".encode())
        out.flush()
        code = subprocess.run(list(argv), cwd=ROOT, env=task_env(gpu), stdout=out,
                              stderr=subprocess.STDOUT).returncode
    if code in KILLED:
        raise StageKilled(f"{key}: killed (exit {code}); log {log}")
    if code != 0:
        raise StageFailed(f"{key}: exit {code}; log {log}")
    return key


def run(tasks: Sequence[Task], profile: dict, address: str | None, max_retries: int,
        num_cpus: int | None) -> list[str]:
    """Submit every task to Ray and wait; the keys of the failed ones."""
    import ray

    # The module's own objects, not __main__'s copies (python -m pipeline.run.launch): workers
    # import them by name, and Ray matches the retried exception by class.
    from pipeline.run.launch import StageKilled, execute

    p = profile["name"]
    # Workers import pipeline.run.launch from this checkout (on a cluster: the same path on
    # every node, a shared file system).
    runtime_env = {"env_vars": {"PYTHONPATH": str(ROOT)}}
    if address:
        ray.init(address=address, log_to_driver=False, runtime_env=runtime_env)
    else:
        ray.init(num_cpus=num_cpus, log_to_driver=False, include_dashboard=False,
                 runtime_env=runtime_env)
    remote = ray.remote(max_retries=max_retries, retry_exceptions=[StageKilled])(execute)
    refs: dict[str, object] = {}
    chunked: dict[str, list[Task]] = {}
    for t in tasks:
        if t.unit is not None:
            chunked.setdefault(t.unit, []).append(t)
    skip: set[str] = set()
    stale = stale_tasks(p, tasks)
    for chunk_tasks in chunked.values():
        if not prepare_chunked_unit(profile, chunk_tasks, stale):
            skip |= {t.key for t in chunk_tasks}
    for t in tasks:
        if t.key in skip:
            continue
        gpu = t.gpus > 0
        refs[t.key] = remote.options(num_cpus=t.cpus, num_gpus=t.gpus).remote(
            t.key, stage_argv(p, t.key), f"build/launch/{p}/{t.key}.log", gpu,
            *[refs[k] for k in t.needs if k in refs])
    failed = []
    for key, ref in refs.items():
        try:
            ray.get(ref)
        except Exception as error:  # noqa: BLE001 - report every failed task, one line each
            failed.append(key)
            cause = getattr(error, "cause", None) or error
            print(f"error: {' '.join(str(cause).split())[:300]}", file=sys.stderr)
    for unit, chunk_tasks in chunked.items():
        if not any(t.key in failed for t in chunk_tasks):
            finish_chunked_unit(p, unit)
    ray.shutdown()
    return failed


def cluster_shape(address: str | None, num_cpus: int | None) -> tuple[int, float]:
    """(CPUs of the largest node, GPUs in the cluster) without starting anything: the local
    machine's, or the cluster's when an address is given."""
    if not address:
        from pipeline.run.estimate import visible_gpus

        return (num_cpus or usable_cores()), float(visible_gpus())
    import ray

    ray.init(address=address, log_to_driver=False)
    nodes = [n["Resources"] for n in ray.nodes() if n.get("Alive")]
    shape = (int(max(n.get("CPU", 1) for n in nodes)), float(sum(n.get("GPU", 0) for n in nodes)))
    ray.shutdown()
    return shape


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.run.launch")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--address", help="a running Ray cluster (e.g. auto or HOST:6379); "
                                          "default: start a local Ray instance")
    parser.add_argument("--seeds-per-task", type=int, default=0,
                        help="split groups into seed chunks of this size (default: 0, whole)")
    parser.add_argument("--gpu-per-task", type=float, default=0.25,
                        help="GPU share of an offline run when the cluster has GPUs "
                             "(default 0.25: four groups per GPU)")
    parser.add_argument("--max-retries", type=int, default=3,
                        help="retries of a task whose process died (default 3)")
    parser.add_argument("--num-cpus", type=int, default=None,
                        help="CPUs of the local Ray instance (default: all)")
    parser.add_argument("--groups", help="only these groups (comma-separated) and the stages "
                                         "that make their inputs (default: every group)")
    parser.add_argument("--dry-run", action="store_true", help="list the tasks; run nothing")
    args = parser.parse_args(argv)
    groups = None if args.groups is None else [g for g in args.groups.split(",") if g]
    if args.seeds_per_task < 0 or args.max_retries < 0 or not 0 <= args.gpu_per_task <= 1:
        raise UsageError("--seeds-per-task and --max-retries must be >= 0 and --gpu-per-task "
                         "in [0, 1]")
    if args.num_cpus is not None and args.num_cpus < 1:
        raise UsageError("--num-cpus must be >= 1")
    profile, grid = load_profile(args.profile), load_grid()
    if not args.dry_run:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise UsageError("Ray is not installed: make setup-ray") from None
    max_cpus, gpus = (args.num_cpus or 1, 0.0) if args.dry_run else cluster_shape(
        args.address, args.num_cpus)
    try:
        tasks = plan(grid, profile, args.seeds_per_task, args.gpu_per_task if gpus else 0.0,
                     max_cpus, groups)
    except GridError as error:
        raise InputError(str(error)) from None
    for t in tasks:
        print(f"{t.key:40s} cpus {t.cpus:g} gpus {t.gpus:g}"
              + (f" after {', '.join(t.needs)}" if t.needs else ""))
    if args.dry_run:
        return 0
    write_launch_files(profile["name"], tasks)
    started = time.perf_counter()
    failed = run(tasks, profile, args.address, args.max_retries, args.num_cpus)
    minutes = (time.perf_counter() - started) / 60
    if failed:
        raise InputError(f"{len(failed)} of {len(tasks)} tasks failed ({', '.join(failed)}); "
                         f"logs in build/launch/{profile['name']}/; rerun to resume")
    print(f"{len(tasks)} tasks done in {minutes:.1f} min; next: make reproduce "
          f"PROFILE={profile['name']} (summary, notebooks, claims, check)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
