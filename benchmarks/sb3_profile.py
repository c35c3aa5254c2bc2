"""Where the time of an SB3 training step goes, what torch threads change, and how fast
sbx (the JAX implementation of the same algorithms, `library = "sbx"`) runs the same steps.

`python benchmarks/sb3_profile.py [--steps 1000] [--methods sac ddpg] [--sbx] [--out F.json]`

For each method: a model is built as a training run builds it (baselines.sb3_runs), warmed
up for `learning_starts` random steps, then `--steps` training steps (one gradient step per
environment step, as in the paper's setting) run under cProfile. The profile's inclusive
times are split into: the gradient update (`train`), acting (the policy's forward pass and
noise), the environment step, the replay buffer (add and sample inside the update are
reported apart) and the rest of SB3's loop. The same steps are then timed without the
profiler with 1 and with 2 torch threads, side by side in one process, so the ratio holds on
any machine even if the absolute rates do not.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import json
import pstats
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baselines.config import RunSettings, default_hyperparameters  # noqa: E402
from baselines.config import sb3_machine_info as machine_info  # noqa: E402
from baselines.sb3_runs import build_model  # noqa: E402

# (part, function-name suffix, file-path fragment) matched against cProfile's entries
PARTS = (
    ("gradient update", "train", "stable_baselines3/"),
    ("replay sample (in the update)", "sample", "buffers.py"),
    ("acting (policy forward + noise)", "_sample_action", "off_policy_algorithm.py"),
    ("environment step", "step", "env/gym_env.py"),
    ("replay add", "add", "buffers.py"),
    ("whole learn()", "learn", "off_policy_algorithm.py"),
)


def _inclusive(stats: pstats.Stats, name: str, fragment: str) -> float:
    total = 0.0
    for (path, _, func), (_, _, _, cumulative, _) in stats.stats.items():  # type: ignore[attr-defined]
        if func == name and fragment in path.replace("\\", "/"):
            total = max(total, cumulative)
    return total


def profile(method: str, steps: int) -> dict:
    hp = default_hyperparameters(method)
    run = dataclasses.replace(RunSettings(), steps=hp.learning_starts + steps)
    model = build_model(method, hp, run, seed=0)
    model.learn(hp.learning_starts)
    profiler = cProfile.Profile()
    profiler.enable()
    model.learn(steps, reset_num_timesteps=False)
    profiler.disable()
    stats = pstats.Stats(profiler)
    times = {part: _inclusive(stats, name, fragment) for part, name, fragment in PARTS}
    whole = times.pop("whole learn()")
    out = {"whole_s": round(whole, 3)}
    for part, seconds in times.items():
        out[part] = {"s": round(seconds, 3), "share": round(seconds / whole, 3)}
    named = times["gradient update"] + times["acting (policy forward + noise)"] + \
        times["environment step"] + times["replay add"]
    out["rest of the loop"] = {"s": round(whole - named, 3),
                               "share": round((whole - named) / whole, 3)}
    return out


def timed(method: str, steps: int, threads: int) -> float:
    """Environment steps per second of `steps` training steps with `threads` torch threads."""
    hp = default_hyperparameters(method)
    run = dataclasses.replace(RunSettings(), steps=hp.learning_starts + steps,
                              torch_threads=threads)
    model = build_model(method, hp, run, seed=0)
    model.learn(hp.learning_starts)
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def timed_sbx(method: str, steps: int) -> float:
    """Environment steps per second of sbx on `steps` training steps (the same settings as
    SB3's, one thread), compile excluded."""
    hp = dataclasses.replace(default_hyperparameters(method), library="sbx")
    run = dataclasses.replace(RunSettings(), steps=hp.learning_starts + steps + 50)
    model = build_model(method, hp, run, seed=0)
    model.learn(hp.learning_starts + 50)  # warm-up and the first (compiling) updates
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="benchmarks/sb3_profile.py")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--methods", nargs="+", default=["sac", "ddpg"],
                        choices=["sac", "ddpg"])
    parser.add_argument("--sbx", action="store_true", help="also time sbx on the same steps")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    if not 10 <= args.steps <= 1_000_000:
        print("error: --steps must be in [10, 1e6]", file=sys.stderr)
        return 2
    report: dict = {"steps": args.steps, "machine": machine_info()}
    for method in args.methods:
        split = profile(method, args.steps)
        rates = {f"SB3, {n} torch thread{'s' if n > 1 else ''}":
                 round(timed(method, args.steps, n), 1) for n in (1, 2)}
        torch.set_num_threads(1)
        if args.sbx:
            rates["sbx (JAX)"] = round(timed_sbx(method, args.steps), 1)
        report[method] = {"profile": split, "env_steps_per_s": rates}
        torch.set_num_threads(1)
        print(f"{method}: {args.steps} training steps, profiled {split['whole_s']} s")
        for part, value in split.items():
            if isinstance(value, dict):
                print(f"  {part:34s} {value['s']:8.2f} s  {100 * value['share']:5.1f} %")
        print("  env steps/s: " + ", ".join(f"{k} {v}" for k, v in rates.items()))
    if args.out:
        args.out.write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
