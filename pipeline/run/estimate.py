"""Expected duration of a profile's run stages from measured rates.

The rates come from `benchmarks/paper_slice.py`, which stores them per device in
benchmarks/rates.json: IQL seed-steps per second (seeds vectorised on one device), evaluation
seconds per seed-episode, whether evaluation overlapped training, and the env steps per second
of one online-learner process, per library (`sb3`, `sbx`).
`python -m pipeline.run.estimate --profile P [--gpus G] [--cores C]` prints the expected duration
on this machine's kind of device and, for a Ray cluster, per resource; with
`--against-runs` it compares the expected seconds per step of each trained group with what
the profile's committed runs on this CPU model measured (target: within ±25 %).

Standard library only: the Makefile runs it with the system Python before `make reproduce`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from infra.machine import RATES_FILE, machine_kind, usable_cores
from infra.paths import ROOT
from pipeline.grid.experiments import GridError, budget, load_grid
from pipeline.grid.kinds import LearnerKind
from pipeline.grid.profiles import load_profile

MEASURED_OFFLINE = "iql"  # the offline learner whose rate `iql_seed_steps_per_s` is
EPISODE_STEPS = 500  # ActiveTrack's time limit; evaluation episodes run to it when tracked


@dataclass(frozen=True)
class Rates:
    """Measured speeds of one kind of device (one entry of benchmarks/rates.json)."""

    device: str  # "cpu" or "gpu" (jax.default_backend())
    device_kind: str
    iql_seed_steps_per_s: float
    eval_s_per_seed_episode: float
    overlap: bool
    sb3_env_steps_per_s: dict[str, float]  # per online learner, on stable-baselines3
    measured: str  # what was run, for the printout
    cores: int = 0  # of the machine that measured them (0: not recorded)
    sbx_env_steps_per_s: dict[str, float] = field(default_factory=dict)  # the same on sbx
    # the machine's layout of vectorised programs (benchmarks/iql_speed.py --rates): 1 for
    # single-threaded processes side by side, 0 for one process on every core; and one
    # process's rate in that layout over `iql_seed_steps_per_s` (one process alone)
    iql_threads: int = 0
    iql_process_share: float = 1.0
    # each other vectorised learner's rate over IQL's, measured side by side
    # (benchmarks/iql_speed.py --learners --rates)
    vectorised_rate_ratios: dict[str, float] = field(default_factory=dict)

    def steps_per_s(self, kind: LearnerKind, learner: str,
                    hyperparameters: Mapping[str, object] | None = None) -> float | None:
        """The measured speed of `learner` with a group's `hyperparameters`: seed-steps per
        second of its one vectorised program, or env steps per second of one of its processes
        on its `library` (None where none was measured; an sbx learner not measured on sbx
        is timed at its SB3 rate, see `stand_in`). A vectorised learner other than IQL runs
        at IQL's rate times its measured ratio (`vectorised_rate_ratios`), or at IQL's rate
        where none was measured."""
        if kind.vectorised_seeds:
            return (self.iql_seed_steps_per_s * self.iql_process_share
                    * self.vectorised_rate_ratios.get(learner, 1.0))
        if library(hyperparameters) == "sbx" and learner in self.sbx_env_steps_per_s:
            return self.sbx_env_steps_per_s[learner]
        return self.sb3_env_steps_per_s.get(learner)

    def stand_in(self, kind: LearnerKind, learner: str,
                 hyperparameters: Mapping[str, object] | None = None) -> str | None:
        """What `steps_per_s` times this learner at where its own rate was not measured
        ("sac on sbx, at SB3's rate"), else None."""
        if kind.vectorised_seeds:
            measured = learner == MEASURED_OFFLINE or learner in self.vectorised_rate_ratios
            return None if measured else f"{learner}, at IQL's rate"
        if library(hyperparameters) == "sbx" and learner not in self.sbx_env_steps_per_s:
            return f"{learner} on sbx, at SB3's rate"
        return None

    @classmethod
    def from_dict(cls, d: dict) -> Rates:
        return cls(str(d["device"]), str(d["device_kind"]), float(d["iql_seed_steps_per_s"]),
                   float(d["eval_s_per_seed_episode"]), bool(d["overlap"]),
                   {k: float(v) for k, v in d["sb3_env_steps_per_s"].items()},
                   str(d.get("measured", "")), int(d.get("cores", 0)),
                   {k: float(v) for k, v in d.get("sbx_env_steps_per_s", {}).items()},
                   int(d.get("iql_threads", 0)), float(d.get("iql_process_share", 1.0)),
                   {k: float(v) for k, v in d.get("vectorised_rate_ratios", {}).items()})

    def side_by_side(self, cores: int) -> int:
        """Vectorised programs that train at once on `cores` cores in this layout."""
        return max(cores, 1) if self.iql_threads == 1 else 1


def library(hyperparameters: Mapping[str, object] | None) -> str:
    """The online library a group's hyper-parameters choose (baselines.config: sb3 unless
    `library` says otherwise)."""
    return str((hyperparameters or {}).get("library", "sb3"))


def load_rates(path: Path = RATES_FILE) -> dict[str, Rates]:
    """Rates per device: this machine's own where they were measured on its kind
    (infra.machine.machine_kind: CPU model and instruction set), else the device's
    ("cpu", "gpu") entry; empty if nothing was measured yet."""
    if not path.is_file():
        return {}
    stored = {k: Rates.from_dict(v) for k, v in json.loads(path.read_text()).items()}
    out = {k: v for k, v in stored.items() if " | " not in k}
    for key, rates in stored.items():
        if key == machine_kind(rates.device, rates.device_kind):
            out[rates.device] = rates
    return out


@dataclass(frozen=True)
class Workload:
    """Seconds of work of one profile's run stages at given rates."""

    iql_train_s: list[float]  # per offline run stage (its seeds in one vectorised program)
    iql_eval_s: list[float]
    sb3_seed_s: list[float]  # per online (group, seed): one process each
    unmeasured: tuple[str, ...] = ()  # learners timed at another's rate (Rates.stand_in)

    def iql_group_s(self, overlap: bool) -> list[float]:
        return [max(t, e) if overlap else t + e
                for t, e in zip(self.iql_train_s, self.iql_eval_s, strict=True)]


def workload(profile_name: str, iql: Rates, sb3: Rates) -> Workload:
    """The run stages of `profile_name` (experiments.toml, profiles.toml) at these rates;
    reference policies (seconds) and datasets and labels (about a minute) are left out."""
    profile = load_profile(profile_name)
    grid = load_grid().for_profile(profile)
    episodes = int(profile["eval_episodes"])
    train, evals, seed_s = [], [], []
    unmeasured: set[str] = set()
    for g in grid.groups:
        b = budget(profile, g.budget)
        seeds = len(b.seed_list)
        kind = g.learner_kind
        if not kind.trains:
            continue
        rates = iql if kind.vectorised_seeds else sb3
        rate = rates.steps_per_s(kind, g.learner, dict(g.hyperparameters))
        stand_in = rates.stand_in(kind, g.learner, dict(g.hyperparameters))
        if stand_in is not None:
            unmeasured.add(stand_in)
        if rate is None:
            raise GridError(f"no measured rate for learner {g.learner!r} in {RATES_FILE}")
        if kind.vectorised_seeds:
            assert b.steps and b.eval_every
            n_evals = len(range(0, b.steps + 1, b.eval_every)) + (b.steps % b.eval_every > 0)
            for _ in range(b.datasets if kind.reads_data else 1):  # a stage per replicate
                train.append(seeds * b.steps / rate)
                evals.append(n_evals * seeds * episodes * iql.eval_s_per_seed_episode)
        else:
            seed_s += [float(b.steps or 0) / rate] * seeds
    return Workload(train, evals, seed_s, tuple(sorted(unmeasured)))


def sb3_wall_s(w: Workload, cores: int) -> float:
    """SB3 seeds as one process per core: the total work spread over the cores, never less
    than the longest seed."""
    if not w.sb3_seed_s:
        return 0.0
    return max(sum(w.sb3_seed_s) / max(cores, 1), max(w.sb3_seed_s))


def expected_s(w: Workload, rates: Rates, cores: int, gpus: int = 0) -> float:
    """Wall seconds of the run stages. On CPUs only, IQL and SB3 share the cores (their
    times add; IQL stages run one at a time, or one per core in a single-threaded layout);
    with G GPUs the IQL groups run on them (spread over G, one group at a time
    per GPU) while SB3 runs on the cores, side by side."""
    iql = w.iql_group_s(rates.overlap)
    if gpus <= 0:
        at_once = rates.side_by_side(cores)
        return max(sum(iql) / at_once, max(iql, default=0.0)) + sb3_wall_s(w, cores)
    per_gpu = max(sum(iql) / gpus, max(iql, default=0.0))
    return max(per_gpu, sb3_wall_s(w, max(cores - gpus, 1)))


TOLERANCE = 0.25  # the estimate's target: within ±25 % of what the runs measured


def seconds_per_step(kind: LearnerKind, learner: str, hyperparameters: Mapping[str, object],
                     rates: Rates, seeds: int, episodes: int, eval_every: int) -> float | None:
    """Expected wall seconds per step of one run of `seeds` seeds (vectorised seeds share
    one run), training and its evaluations; None where no rate was measured."""
    rate = rates.steps_per_s(kind, learner, dict(hyperparameters))
    if rate is None:
        return None
    if not kind.vectorised_seeds:
        return 1.0 / rate
    evals = seeds * episodes * rates.eval_s_per_seed_episode / eval_every
    return seeds / rate + (0.0 if rates.overlap else evals)


def against_runs(profile_name: str, rates: Rates, root: Path = ROOT) -> list[dict]:
    """For each trained group, the expected seconds per step of its runs beside what its
    committed runs on this CPU model measured (each run's provenance wall-clock over the
    last step its records reached), median over runs; ratio = expected / measured."""
    from infra.jsonl import read_jsonl  # numpy: not for the Makefile's system Python
    from infra.machine import cpu_model

    profile = load_profile(profile_name)
    grid = load_grid().for_profile(profile)
    episodes = int(profile["eval_episodes"])
    out = []
    for g in grid.groups:
        kind = g.learner_kind
        if not kind.trains:
            continue
        b = budget(profile, g.budget)
        measured = []
        for prov in sorted((root / "results" / profile_name / g.run_dir).rglob(
                "*provenance.json")):
            info = json.loads(prov.read_text())
            records = prov.parent / (prov.name.replace(".provenance.json", ".jsonl")
                                     if prov.name != "provenance.json" else "results.jsonl")
            if info.get("machine", {}).get("cpu") != cpu_model() or not records.is_file():
                continue
            rows = read_jsonl(records)
            last, seeds = max(r["step"] for r in rows), len({r["seed"] for r in rows})
            if last > 0:
                measured.append((info["time"]["wall_s"] / last, seeds))
        if not measured:
            continue
        per_step = sorted(m for m, _ in measured)[len(measured) // 2]
        seeds = measured[0][1]
        expected = seconds_per_step(kind, g.learner, dict(g.hyperparameters), rates, seeds,
                                    episodes, int(b.eval_every or 1))
        out.append({"group": g.name, "runs": len(measured), "seeds_per_run": seeds,
                    "expected_s_per_step": expected, "measured_s_per_step": per_step,
                    "ratio": None if expected is None else expected / per_step})
    return out


def against_runs_report(profile: str, rows: Sequence[dict]) -> list[str]:
    """One line per group: expected and measured seconds per step, and the verdict."""
    if not rows:
        return [f"profile {profile}: no committed run of this CPU model to compare with"]
    lines = [f"profile {profile}: expected (this machine kind's rates) against measured "
             f"(its committed runs on this CPU), seconds per step; target ±{TOLERANCE:.0%}"]
    for r in rows:
        ratio = r["ratio"]
        verdict = ("no rate" if ratio is None else "within" if abs(ratio - 1) <= TOLERANCE
                   else "outside")
        lines.append(f"  {r['group']}: {r['runs']} runs of {r['seeds_per_run']} seed(s), "
                     f"expected {r['expected_s_per_step'] or float('nan'):.4f}, measured "
                     f"{r['measured_s_per_step']:.4f}, ratio "
                     f"{float('nan') if ratio is None else ratio:.2f}: {verdict}")
    return lines


def hours(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.0f} min"


def report(profile: str, rates: dict[str, Rates], cores: int, gpus: int) -> list[str]:
    """Lines describing the expected duration of `profile` with `cores` and `gpus`."""
    cpu = rates.get("cpu")
    if cpu is None:
        return [f"expected duration of profile {profile}: no measured rates "
                f"({RATES_FILE.name} missing; run benchmarks/paper_slice.py)"]
    lines = []
    w_cpu = workload(profile, cpu, cpu)
    where = (f"{cores} CPU cores" if cpu.cores in (0, cores) else
             f"{cores} CPU cores (IQL at the rate of {cpu.cores} cores, SB3 over {cores})")
    lines.append(f"expected duration of profile {profile} on {where}: about "
                 f"{hours(expected_s(w_cpu, cpu, cores))} (IQL "
                 f"{cpu.iql_seed_steps_per_s:.0f} seed-steps/s, SAC "
                 f"{cpu.sb3_env_steps_per_s.get('sac', 0):.0f} and DDPG "
                 f"{cpu.sb3_env_steps_per_s.get('ddpg', 0):.0f} env steps/s per core"
                 + "".join(f", {m} {r:.0f} on sbx" for m, r in cpu.sbx_env_steps_per_s.items())
                 + f"; {cpu.measured})")
    if w_cpu.unmeasured:
        lines.append(f"  not measured, timed at another learner's rate: "
                     f"{'; '.join(w_cpu.unmeasured)}")
    gpu = rates.get("gpu")
    if gpus > 0 and gpu is None:
        lines.append(f"expected duration with {gpus} GPU(s): not yet measured (run "
                     "benchmarks/paper_slice.py on this machine; it adds the GPU rates)")
    elif gpu is not None:
        w_gpu = workload(profile, gpu, gpu)
        lines.append(f"expected duration with {max(gpus, 1)} GPU(s) ({gpu.device_kind}) and "
                     f"{cores} cores: about {hours(expected_s(w_gpu, gpu, cores, max(gpus, 1)))}"
                     f" (IQL {gpu.iql_seed_steps_per_s:.0f} seed-steps/s; {gpu.measured})")
    return lines


def visible_gpus() -> int:
    """NVIDIA GPUs this machine shows (CUDA_VISIBLE_DEVICES, else /proc/driver/nvidia)."""
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None:
        return len([d for d in visible.split(",") if d.strip() and d.strip() != "-1"])
    gpus = Path("/proc/driver/nvidia/gpus")
    return len(list(gpus.iterdir())) if gpus.is_dir() else 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.run.estimate")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--cores", type=int, default=None, help="default: this machine's")
    parser.add_argument("--gpus", type=int, default=None, help="default: this machine's")
    parser.add_argument("--against-runs", action="store_true",
                        help="compare the expected seconds per step with the profile's "
                             "committed runs on this CPU model")
    args = parser.parse_args(argv)
    cores = args.cores if args.cores is not None else usable_cores()
    gpus = args.gpus if args.gpus is not None else visible_gpus()
    if cores < 1 or gpus < 0:
        print("error: --cores must be >= 1 and --gpus >= 0", file=sys.stderr)
        return 2
    try:
        if args.against_runs:
            cpu = load_rates().get("cpu")
            if cpu is None:
                raise ValueError(f"no measured rates in {RATES_FILE}")
            lines = against_runs_report(args.profile, against_runs(args.profile, cpu))
        else:
            lines = report(args.profile, load_rates(), cores, gpus)
    except (GridError, KeyError, ValueError, OSError) as error:
        message = error.args[0] if isinstance(error, KeyError) else str(error)
        print(f"error: {message}", file=sys.stderr)
        return 1
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
