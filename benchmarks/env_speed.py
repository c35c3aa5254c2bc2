"""Env speed: steps/s without rendering (one env, a batch of 64) and rendered frames/s.

Usage: python benchmarks/env_speed.py [--seconds 3]
Targets on the project's 2-core CPU: >= 3,000 steps/s single, >= 20,000 env-steps/s batched,
>= 80 frames/s at 128x128 (lavapipe).
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import env  # noqa: F401  (registers ActiveTrack-v0)
from env.batched import BatchedActiveTrack


def single_env_rate(seconds: float) -> float:
    e = gym.make("ActiveTrack-v0")
    e.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, (4096, 3)).astype(np.float32)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for a in actions[:256]:
            _, _, terminated, truncated, _ = e.step(a)
            steps += 1
            if terminated or truncated:
                e.reset()
    return steps / (time.perf_counter() - start)


def batched_rate(seconds: float, n: int = 64) -> float:
    sim = BatchedActiveTrack(n)
    sim.reset(np.arange(n))
    actions = np.zeros((n, 3))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(50):
            sim.step(actions)
            steps += n
        if not sim.active.any():
            sim.reset(np.arange(n))
    return steps / (time.perf_counter() - start)


def render_rate(size: int, seconds: float) -> float:
    from env.scene import SceneRenderer

    sim = BatchedActiveTrack(1)
    sim.reset(np.array([0]))
    renderer = SceneRenderer(sim.task, size)
    renderer.endoscope_rgb(sim)
    frames, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        sim.step(np.array([[0.1, 0.05, 0.0]]))
        renderer.endoscope_rgb(sim)
        frames += 1
    return frames / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=2.0, help="per measurement")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = [
        ("single env, steps/s (gym.make, no render)", lambda: single_env_rate(args.seconds), 3000),
        ("batch of 64, env-steps/s (no render)", lambda: batched_rate(args.seconds), 20000),
        ("rendered frames/s, 128x128", lambda: render_rate(128, args.seconds), 80),
        ("rendered frames/s, 256x256", lambda: render_rate(256, args.seconds), None),
    ]
    print(f"{'measurement':45s} {'median':>10s} {'target':>8s}")
    for name, fn, target in rows:
        try:
            value = statistics.median(fn() for _ in range(args.repeats))
        except RuntimeError as error:  # no render device
            print(f"{name:45s} {'n/a':>10s}  ({error})")
            continue
        mark = "" if target is None else ("ok" if value >= target else "BELOW")
        print(f"{name:45s} {value:10.0f} {target or '':>8} {mark}")


if __name__ == "__main__":
    main()
