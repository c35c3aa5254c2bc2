"""Every stage of a profile, resolved once from the grid (pipeline.grid.experiments) into typed
specs (pipeline.grid.stage_spec): collect each dataset replicate, cut its best-k demonstrations,
label it, export it to Minari, and train or evaluate each group. Make rules, the recheck,
the launcher and the status report all start from `stages(grid, profile)`.

Standard library only: the Makefile runs pipeline.run.makefile with the system Python.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

from infra.paths import FINAL_SUFFIX
from infra.seeds import MAX_SEED
from pipeline.grid.experiments import (
    Budget,
    Grid,
    GridError,
    Group,
    budget,
    hyperparameter_arguments,
    replicate_name,
)
from pipeline.grid.kinds import LabelCommand, RunCommand
from pipeline.grid.sources import import_closure
from pipeline.grid.stage_spec import StageSpec

MINARI_NAMESPACE = "activetrack"


@cache
def _closure(entry: str) -> tuple[str, ...]:
    return tuple(import_closure(entry))


def spec(key: str, kind: str, targets: Sequence[str], inputs: Sequence[str],
         entry: str, arguments: Sequence[str], **rest: object) -> StageSpec:
    """A stage running `python -m <entry> <arguments>`, its sources that module's imports."""
    return StageSpec(key=key, kind=kind, targets=tuple(targets), inputs=tuple(inputs),
                     argv=("-m", entry, *arguments), entry=entry, sources=_closure(entry),
                     **rest)  # type: ignore[arg-type]


def dataset_dir(profile: dict, dataset: str) -> str:
    """Where a dataset replicate and its labels live: data/<profile>/<dataset> (made by every
    checkout), or, in a resumable profile, results/<profile>/data/<dataset>: committed with
    the runs, since a run resumed in another sitting must train on the very files it started
    on (OTR labels made on another CPU differ in their last bits)."""
    p = profile["name"]
    if profile.get("resumable", False):
        return f"results/{p}/data/{dataset}"
    return f"data/{p}/{dataset}"


def experts_file(grid: Grid, profile: dict, dataset: str, labeller: str,
                 replicate: int = 0) -> str:
    """The demonstrations an OTR labeller uses: all of them, or a best-k subset."""
    d = dataset_dir(profile, replicate_name(dataset, replicate))
    demos = grid.labellers[labeller].demos
    assert demos is not None  # an OTR labeller has them (pipeline.grid.rows)
    if demos > profile["experts"]:
        raise GridError(f"labeller {labeller!r} wants {demos} demos; profile "
                        f"{profile['name']!r} collects {profile['experts']}")
    return f"{d}/experts.npz" if demos == profile["experts"] else f"{d}/experts-{demos}.npz"


def labelled_file(grid: Grid, profile: dict, dataset: str, labeller: str,
                  replicate: int = 0) -> str:
    """The dataset file an offline learner reads for (dataset replicate, labeller)."""
    d = dataset_dir(profile, replicate_name(dataset, replicate))
    if grid.labellers[labeller].labeller_kind.writes_labels:
        return f"{d}/labels-{labeller}.npz"
    return f"{d}/unlabeled.npz"  # the true reward is stored with the data; none needs none


def stamp(profile: str, group: str) -> str:
    """Untracked marker of a finished run stage (a fresh clone has none, so every run
    stage reruns there)."""
    return f"build/stamps/{profile}/{group}"


def dataset_seed(grid: Grid, profile: dict, dataset: str, replicate: int) -> int:
    """The collection seed of replicate r: data_seed + seed_offset + r."""
    return profile["data_seed"] + grid.datasets[dataset].seed_offset + replicate


def _check_disjoint_seeds(grid: Grid, profile: dict) -> None:
    seen: dict[int, str] = {}
    for ds, n in grid.dataset_replicates(profile).items():
        for r in range(n):
            seed = dataset_seed(grid, profile, ds, r)
            if seed > MAX_SEED:
                raise GridError(f"dataset {replicate_name(ds, r)} of profile "
                                f"{profile['name']!r} would be collected with seed {seed}, past "
                                f"the largest episode seed block {MAX_SEED} (data_seed + "
                                "seed_offset + replicate)")
            if seed in seen:
                raise GridError(f"dataset {replicate_name(ds, r)} and {seen[seed]} share "
                                f"collection seed {seed}")
            seen[seed] = replicate_name(ds, r)


def data_stage(grid: Grid, profile: dict, ds: str, replicate: int) -> StageSpec:
    """Collect replicate r of dataset `ds` (demonstrations and unlabeled trajectories) into
    an emptied folder, keeping the datasets' descriptions under results/."""
    p = profile["name"]
    name = replicate_name(ds, replicate)
    d = dataset_dir(profile, name)
    row = grid.datasets[ds]
    options = grid.tasks[row.task].arguments()
    seed = str(dataset_seed(grid, profile, ds, replicate))
    experts = str(profile["experts"])
    if row.collected:
        entry = "env"
        arguments = ["collect", "--out", d, "--seed", seed, "--experts", experts,
                     "--unlabeled", str(profile["unlabeled"]), *options,
                     "--mixture", str(row.mixture)]
    else:
        if "replay_steps" not in profile:
            raise GridError(f"profile {p!r} lacks replay_steps (dataset {ds} is a replay)")
        entry = "baselines"
        arguments = ["replay", str(row.learner), "--seed", seed,
                     "--steps", str(profile["replay_steps"]), "--experts", experts,
                     *options, "--out", d]
    keep = f"results/{p}/datasets/{name}"
    copies = tuple((f"{d}/{part}.json", f"{keep}/{part}.json") for part in ("experts", "unlabeled"))
    return spec(f"data-{name}", "data",
                (f"{d}/experts.npz", f"{d}/unlabeled.npz", *(kept for _, kept in copies)), (),
                entry, arguments, clear=(d,), copies=copies)


def subset_stage(profile: dict, ds: str, replicate: int, best: int) -> StageSpec:
    """The `best` highest-return demonstrations of replicate r of dataset `ds`."""
    d = dataset_dir(profile, replicate_name(ds, replicate))
    return spec(f"subset-{replicate_name(ds, replicate)}-{best}", "subset",
                (f"{d}/experts-{best}.npz",), (f"{d}/experts.npz",), "env",
                ["subset", "--data", f"{d}/experts.npz", "--best", str(best),
                 "--out", f"{d}/experts-{best}.npz"])


def label_stage(grid: Grid, profile: dict, ds: str, lab: str, replicate: int) -> StageSpec:
    """Label replicate r of dataset `ds` with labeller `lab` (OTR or a constant), keeping the
    labels' statistics under results/."""
    p = profile["name"]
    name = replicate_name(ds, replicate)
    d = dataset_dir(profile, name)
    target = labelled_file(grid, profile, ds, lab, replicate)
    row = grid.labellers[lab]
    kind = row.labeller_kind
    if kind.command is None:
        raise GridError(f"labeller {lab!r} ({kind.name}) writes no labels")
    entry, arguments, inputs = kind.command(LabelCommand(
        unlabeled=f"{d}/unlabeled.npz", out=target,
        experts=experts_file(grid, profile, ds, lab, replicate) if kind.uses_demos else None,
        options=row.options, value=row.value))
    stats = (f"{target.removesuffix('.npz')}.json", f"results/{p}/labels/{name}/{lab}.json")
    return spec(f"label-{name}-{lab}", "label", (target, stats[1]), inputs, entry, arguments,
                copies=(stats,))


def export_stage(profile: dict, ds: str) -> StageSpec:
    """Export replicate 0 of dataset `ds` as Minari datasets under data/<profile>/minari/
    (env.minari_export): activetrack/<name>/{expert,unlabeled}-v<N>."""
    p = profile["name"]
    d = dataset_dir(profile, ds)
    root = f"data/{p}/minari"
    base, _, version = ds.rpartition("-v")
    if not base or not version.isdigit():
        raise GridError(f"dataset {ds!r}: a Minari export needs a name ending in -v<N>")
    targets = tuple(f"{root}/{MINARI_NAMESPACE}/{base}/{part}-v{version}/data/metadata.json"
                    for part in ("expert", "unlabeled"))
    return spec(f"minari-{ds}", "export", targets, (f"{d}/experts.npz", f"{d}/unlabeled.npz"),
                "env.minari_export",
                ["--data", d, "--name", f"{MINARI_NAMESPACE}/{ds}", "--out", root])


@dataclass(frozen=True)
class DatasetStage:
    """A data, subset or label stage with what it makes: replicate `replicate` of dataset
    `dataset` (labelled by `labeller`, for a label stage)."""

    spec: StageSpec
    dataset: str
    replicate: int
    labeller: str | None = None


def stages(grid: Grid, profile: dict) -> list[StageSpec]:
    """Every stage of `profile`, in dependency order."""
    grid = grid.for_profile(profile)
    out = [d.spec for d in dataset_stages(grid, profile)]
    out += [export_stage(profile, ds) for ds in grid.used_datasets()]
    for g in grid.groups:
        out += run_stages(grid, profile, g)
    return out


def dataset_stages(grid: Grid, profile: dict) -> list[DatasetStage]:
    """The data, subset and label stages of `profile`, in dependency order. In a resumable
    profile the datasets, demo subsets and labels are made once and committed
    (StageSpec.once), and their stages empty no folder: a dataset's folder holds the
    committed labels made from it, so a data stage rerun for one deleted file writes its set
    over what is there, and the labels' recorded input hashes (infra.fileset) then say
    whether they still fit."""
    grid = grid.for_profile(profile)
    _check_disjoint_seeds(grid, profile)
    out: list[DatasetStage] = []
    pairs = grid.replicates(profile)
    for ds, n in grid.dataset_replicates(profile).items():
        for r in range(n):
            out.append(DatasetStage(data_stage(grid, profile, ds, r), ds, r))
            demos = [grid.labellers[lab].demos for (ds2, lab), m in pairs.items()
                     if ds2 == ds and r < m and grid.labellers[lab].labeller_kind.uses_demos]
            subsets = sorted({k for k in demos if k is not None and k < profile["experts"]})
            out += [DatasetStage(subset_stage(profile, ds, r, k), ds, r) for k in subsets]
    for (ds, lab), n in pairs.items():
        if grid.labellers[lab].labeller_kind.writes_labels:
            out += [DatasetStage(label_stage(grid, profile, ds, lab, r), ds, r, lab)
                    for r in range(n)]
    if profile.get("resumable", False):
        out = [dataclasses.replace(d, spec=dataclasses.replace(d.spec, once=True, clear=()))
               for d in out]
    return out


def run_stages(grid: Grid, profile: dict, g: Group) -> list[StageSpec]:
    """The stages that train or evaluate group `g`: one into results/<profile>/runs/<name>/,
    or one per dataset replicate r into runs/<name>/d<r>/ when its budget has several. In a
    resumable profile, a budget's `seeds_per_stage` splits each into seed chunks
    (runs/<name>[/d<r>]/seeds-a-b/) and its `steps_per_stage` each chunk into stages that
    train on from where the one before stopped."""
    b, kind = budget(profile, g.budget), g.learner_kind
    replicates: list[int | None] = (
        [None] if not kind.reads_data or b.datasets == 1 else list(range(b.datasets)))
    ends = b.stage_ends() if kind.trains else [None]
    out = []
    for r in replicates:
        chunks: list[list[int] | None] = [None]
        if b.seeds_per_stage is not None and kind.trains:
            chunks = list(seed_chunks(b.replicate_seeds(r), b.seeds_per_stage))
        for chunk in chunks:
            before: StageSpec | None = None
            for end in ends:
                stop = None if end is None or end == b.steps else end
                one = run_stage(grid, profile, g, r, chunk, stop_at=stop, after=before)
                out.append(one)
                before = one
    return out


def chunk_name(seeds: Sequence[int]) -> str:
    """Folder (below a run folder) of one seed chunk: seeds-0-4, or seeds-1_3_8 when the
    seeds are not consecutive (never d<r>, the dataset-replicate folders)."""
    seeds = list(seeds)
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"seeds-{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"seeds-{seeds[0]}"
    return "seeds-" + "_".join(str(s) for s in seeds)


def seed_chunks(seeds: Sequence[int], size: int) -> list[list[int]]:
    """`seeds` cut, in order, into chunks of at most `size`."""
    if size < 1:
        raise GridError("a seed chunk holds at least one seed")
    seeds = list(seeds)
    return [seeds[i:i + size] for i in range(0, len(seeds), size)]


def _seed_text(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if len(seeds) > 1 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


def run_stage(grid: Grid, profile: dict, g: Group, replicate: int | None = None,
              chunk: Sequence[int] | None = None, stop_at: int | None = None,
              after: StageSpec | None = None) -> StageSpec:
    """The stage that trains or evaluates group `g` (on one dataset replicate, if given)
    into results/<profile>/runs/<name>/[d<r>/], or, given a `chunk` of its seeds, those seeds
    into <that folder>/<chunk_name>/ (an online learner writes <chunk folder>/<learner>/, as
    `baselines` writes <out>/<learner>/), with as many SB3 worker processes as the chunk has
    seeds. With `stop_at` it trains only to that step (`--stop-at`), and `after` is the stage
    of the same run that trains to the step before. The launcher (pipeline/run/launch.py) makes
    chunk stages of its own; a resumable profile's budgets declare theirs.

    Outside a resumable profile a run stage starts from an empty folder unless an
    interrupted run of this checkout left its marker (<stamp>.started); in a resumable
    profile it never clears: the learner skips a finished run with the same settings,
    resumes a partial one from its checkpoint, and refuses one with other settings."""
    p = profile["name"]
    b = budget(profile, g.budget)
    resumable = bool(profile.get("resumable", False))
    wanted = b.replicate_seeds(replicate)
    seeds = tuple(wanted if chunk is None else chunk)
    if chunk is not None and (not chunk or any(s not in wanted for s in chunk)):
        raise GridError(f"group {g.name}: seed chunk {list(chunk)} is not part of its "
                        f"seeds {_seed_text(wanted)}")
    if list(seeds) != b.seed_list:
        b = Budget(b.name, _seed_text(seeds), b.steps, b.eval_every, b.datasets)
    run_dir = f"results/{p}/{g.run_dir}"
    key = g.name
    if replicate is not None:
        run_dir, key = f"{run_dir}/d{replicate}", f"{g.name}-d{replicate}"
    sub = "" if chunk is None else f"/{chunk_name(chunk)}"
    run_dir += sub
    runs = f"results/{p}/{g.baselines_out}" if chunk is None else run_dir
    kind = g.learner_kind
    episodes = str(profile["eval_episodes"])
    if stop_at is not None and (not kind.trains or b.steps is None
                                or not 0 < stop_at < b.steps):
        raise GridError(f"group {g.name}: cannot stop at step {stop_at}")
    if kind.trains and (b.steps is None or b.eval_every is None):
        raise GridError(f"profile {p!r} budget {b.name!r} needs steps and eval_every "
                        f"(group {g.name})")
    final = profile.get("final_episodes", 0)
    finals = ("--final-episodes", str(final)) if final else ()
    data = (labelled_file(grid, profile, g.dataset, g.labeller,  # type: ignore[arg-type]
                          replicate or 0) if kind.reads_data else None)
    entry, arguments = kind.command(RunCommand(
        learner=g.learner, seeds=b.seeds, out=runs if kind.nested_out else run_dir,
        cadence=("--steps", str(b.steps), "--eval-every", str(b.eval_every),
                 "--eval-episodes", episodes, *finals),
        episodes=episodes, finals=finals,
        hyperparameters=tuple(hyperparameter_arguments(g.hyperparameters)),
        task_options=tuple(grid.tasks[g.task].arguments()),
        stop=() if stop_at is None else ("--stop-at", str(stop_at)),
        workers=() if chunk is None or kind.vectorised_seeds else ("--workers", str(len(chunk))),
        module=grid.learners[g.learner].module, data=data, rewards=g.rewards))
    inputs: tuple[str, ...] = () if data is None else (data,)
    s = stamp(p, key) + sub + ("" if stop_at is None else f"-to{stop_at}")
    if after is not None:
        inputs = (*inputs, after.targets[0])
    start = 0 if after is None else (after.stop_at or 0)
    trained = None if b.steps is None else (stop_at or b.steps) - start
    where = {"group": g.name, "replicate": replicate, "seeds": seeds,
             "chunk": chunk is not None, "stop_at": stop_at, "steps": trained,
             "run_dir": run_dir}
    stage_key = f"run-{key}{sub.replace('/', '-')}{'' if stop_at is None else f'-to{stop_at}'}"
    if resumable and not kind.trains:
        # deterministic evaluations, committed with the runs: made once, like the inputs
        targets = tuple(f"{runs}/{g.learner}/seed{seed}{suffix}" for seed in seeds
                        for suffix in (".jsonl", *([FINAL_SUFFIX] if final else [])))
        return spec(stage_key, "run", targets, inputs, entry, arguments, once=True, **where)
    if resumable:
        return spec(stage_key, "run", (f"{s}.done",), inputs, entry, arguments,
                    stamp=f"{s}.done", **where)
    # A run that never started (or whose stage is out of date) starts from an empty folder;
    # one interrupted in this checkout (its marker present) resumes from its checkpoint.
    strays = (f"results/{p}/{g.run_dir}" if replicate is not None and chunk is None
              else None)  # a single-dataset run's leftovers beside the d<r>/ folders
    return spec(stage_key, "run", (f"{s}.done",), inputs, entry, arguments, clear=(run_dir,),
                strays=strays, marker=f"{s}.started", stamp=f"{s}.done", **where)
