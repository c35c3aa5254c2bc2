"""A fixed slice of the paper profile on this machine's JAX device, and the whole profile
extrapolated from it.

Trains one IQL group of the grid (default otr10: 10 seeds, 20,000 gradient steps, an
evaluation of 10 episodes per seed every 10,000, as the paper profile evaluates) through the
real lifecycle (iql.train: checkpoints, records, evaluation beside training on an
accelerator), reads the time it spent training and evaluating from the run's provenance,
times SAC and DDPG on SB3 and on sbx for a few hundred env steps (one process, one thread,
each), stores the rates under this machine's kind in benchmarks/rates.json and prints the
paper profile's expected duration (pipeline.run.estimate).

    .venv/bin/python benchmarks/paper_slice.py [--group otr10] [--seeds 0-9] [--steps 20000]
        [--eval-every 10000] [--sb3-steps 500] [--online-only] [--no-store]

The group's labelled dataset is made by make (`make <file> PROFILE=paper`) if it is missing.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from baselines.config import LIBRARIES  # noqa: E402
from infra.atomic import save_json  # noqa: E402
from infra.machine import machine_kind, usable_cores  # noqa: E402
from infra.seeds import parse_seed_list  # noqa: E402
from pipeline.grid.experiments import load_grid  # noqa: E402
from pipeline.grid.profiles import load_profile  # noqa: E402
from pipeline.grid.stages import labelled_file  # noqa: E402
from pipeline.run import estimate  # noqa: E402


def dataset_for(group: str, profile: str) -> Path:
    """The labelled dataset of an offline group, made with make when missing."""
    grid = load_grid()
    g = grid.group(group)
    if not g.learner_kind.reads_data:
        raise SystemExit(f"error: group {group!r} is not an offline (IQL) group")
    path = labelled_file(grid, load_profile(profile), g.dataset,  # type: ignore[arg-type]
                         g.labeller)
    if not (ROOT / path).is_file():
        subprocess.run(["make", "--no-print-directory", path, f"PROFILE={profile}"], cwd=ROOT,
                       check=True)
    return ROOT / path


def time_iql(group: str, profile: str, seeds: list[int], steps: int, eval_every: int,
             episodes: int, out: Path) -> dict:
    """Train the slice into `out`; its seconds of training and evaluation, and the device."""
    import jax

    from iql import data as data_mod
    from iql import train as train_mod
    from iql.config import IQLConfig, RunSettings
    from iql.task import resolve_task

    grid = load_grid()
    g = grid.group(group)
    path = dataset_for(group, profile)
    hp = IQLConfig()
    run = RunSettings(steps=steps, eval_every=eval_every, eval_episodes=episodes)
    data = data_mod.load_dataset(path, g.rewards, hp.reward_scale)
    task, _ = resolve_task(path, None)
    train_mod.train(g.learner, g.rewards, hp, run, data, seeds, out, train_mod.env_backend(),
                    task=task, dataset_path=path, progress=False)
    spent = json.loads((out / "provenance.json").read_text())["time"]
    n_evals = len(run.eval_steps())
    # Evaluation time grows with episode length (an episode ends when the cube is lost):
    # scaled to full-length episodes, as a trained policy mostly plays them.
    lengths = [n for r in train_mod.read_records(out) for n in r["lengths"]]
    full = estimate.EPISODE_STEPS * len(lengths) / max(sum(lengths), 1)
    return {
        "device": jax.default_backend(),
        "device_kind": jax.devices()[0].device_kind,
        "train_s": spent["train_s"], "eval_s": spent["eval_s"],
        "checkpoint_s": spent["checkpoint_s"], "wall_s": spent["wall_s"],
        "evaluations": n_evals,
        "iql_seed_steps_per_s": round(len(seeds) * steps / spent["train_s"], 2),
        "mean_episode_length": round(sum(lengths) / len(lengths), 1),
        "eval_s_per_seed_episode": round(spent["eval_s"] * full / len(lengths), 5),
        "overlap": train_mod.overlap_default(),
    }


def online_rates(library: str, steps: int) -> dict[str, float]:
    """SAC's and DDPG's env steps per CPU-second on `library`, each timed by `python -m
    baselines speed` in a process of its own (one thread, as a training run: XLA reads its
    thread count when JAX starts, which this process has done for IQL). Per CPU-second, not
    per wall second: sbx runs its updates on XLA's thread beside the Python thread that
    steps the environment (about 1.7 cores busy), while a sitting or the estimate gives
    each process one core."""
    with tempfile.TemporaryDirectory(prefix="online-speed-") as tmp:
        out = Path(tmp) / "speed.json"
        subprocess.run([sys.executable, "-m", "baselines", "speed", "sac", "ddpg", "--steps",
                        str(steps), "--library", library, "--out", str(out)], cwd=ROOT,
                       check=True)
        return {r["method"]: r["env_steps_per_cpu_s"] for r in json.loads(out.read_text())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="benchmarks/paper_slice.py")
    parser.add_argument("--profile", default="paper", help="whose data and estimate")
    parser.add_argument("--group", default=load_grid().role("headline").name,
                        help="an offline group (default: the headline role's)")
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--eval-every", type=int, default=10_000)
    parser.add_argument("--sb3-steps", type=int, default=500,
                        help="env steps timed per online method and library after its "
                             "warm-up (0: keep the stored rates)")
    parser.add_argument("--online-only", action="store_true",
                        help="time only the online learners; keep the IQL rates stored for "
                             "this machine's kind")
    parser.add_argument("--no-store", action="store_true", help="do not update rates.json")
    args = parser.parse_args(argv)
    seeds = parse_seed_list(args.seeds)
    episodes = int(load_profile(args.profile)["eval_episodes"])
    stored = json.loads(estimate.RATES_FILE.read_text()) if estimate.RATES_FILE.is_file() else {}
    if args.online_only:
        if machine_kind("cpu") not in stored or args.sb3_steps <= 0:
            raise SystemExit(f"error: --online-only needs --sb3-steps > 0 and IQL rates of "
                             f"{machine_kind('cpu')!r} in {estimate.RATES_FILE.name}")
        iql = {k: v for k, v in stored[machine_kind("cpu")].items()
               if not k.endswith("_env_steps_per_s") and k not in ("cores", "measured")}
    else:
        with tempfile.TemporaryDirectory(prefix="paper-slice-") as tmp:
            iql = time_iql(args.group, args.profile, seeds, args.steps, args.eval_every,
                           episodes, Path(tmp) / "run")
    online = {f"{lib}_env_steps_per_s": stored.get("cpu", {}).get(f"{lib}_env_steps_per_s", {})
              for lib in LIBRARIES}
    if args.sb3_steps > 0:
        online = {f"{lib}_env_steps_per_s": online_rates(lib, args.sb3_steps)
                  for lib in LIBRARIES}
    cores = usable_cores()
    measured = (f"{args.group} ({args.profile}) {len(seeds)} seeds x {args.steps} steps, "
                f"eval every {args.eval_every}, on {iql['device_kind']} with {cores} cores; "
                f"online learners per CPU-second; {dt.date.today().isoformat()}")
    if args.online_only:
        kept = stored[machine_kind("cpu")]["measured"].split("; online learners")[0]
        measured = (f"{kept}; online learners "
                    f"{args.sb3_steps} steps each, {dt.date.today().isoformat()}")
    entry = {**iql, **online, "cores": cores, "measured": measured}
    share = iql["eval_s"] / max(iql["train_s"] + iql["eval_s"], 1e-9)
    print(f"device {iql['device']} ({iql['device_kind']}): IQL "
          f"{iql['iql_seed_steps_per_s']:.1f} seed-steps/s over {len(seeds)} seeds "
          f"(training {iql['train_s']:.1f} s incl. compilation, evaluation {iql['eval_s']:.1f} s "
          f"= {100 * share:.0f} % of the two, {iql['evaluations']} evaluations"
          f"{', overlapped with training' if iql['overlap'] else ''}); env steps/s "
          + ", ".join(f"{m} {r:.1f} ({key.split('_')[0]})" for key, rates in online.items()
                      for m, r in rates.items()))
    if not args.no_store:  # under this machine's kind: machines of one device differ
        key = machine_kind(iql["device"], iql["device_kind"])
        layout = {k: v for k, v in stored.get(key, {}).items()  # benchmarks/iql_speed.py's
                  if k.startswith("iql_layout") or k in ("iql_threads", "iql_process_share")}
        stored[key] = {**entry, **layout}
        save_json(estimate.RATES_FILE, stored)
        print(f"stored in {estimate.RATES_FILE.relative_to(ROOT)}")
    rates = {**estimate.load_rates(), iql["device"]: estimate.Rates.from_dict(entry)}
    if "cpu" not in rates:
        rates["cpu"] = estimate.Rates.from_dict({**entry, "device": "cpu"})
    for line in estimate.report("paper", rates, usable_cores(),
                                max(estimate.visible_gpus(), int(iql["device"] == "gpu"))):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
