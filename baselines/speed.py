"""Training speed of SAC / DDPG on this machine: env steps per second once updates run."""

from __future__ import annotations

import dataclasses
import os
import time

import torch

from baselines.config import Hyperparameters, RunSettings, default_hyperparameters
from baselines.config import sb3_machine_info as machine_info
from baselines.sb3_runs import build_model


def measure_speed(
    method: str,
    steps: int = 3000,
    seed: int = 0,
    hp: Hyperparameters | None = None,
    run: RunSettings | None = None,
    untimed: int = 50,
) -> dict:
    """Time `steps` training env steps after the `learning_starts` warm-up and `untimed`
    training steps more (where sbx compiles its updates, on threads of XLA's own).

    Uses one torch thread, like a training run. Load averages are recorded because the
    figure depends on what else the machine is doing.
    """
    hp = hp or default_hyperparameters(method)
    run = run or RunSettings()
    torch.set_num_threads(run.torch_threads)
    budget = dataclasses.replace(run, steps=hp.learning_starts + untimed + steps)
    model = build_model(method, hp, budget, seed)
    model.learn(hp.learning_starts)  # random actions, no updates yet
    if untimed:
        model.learn(untimed, reset_num_timesteps=False)
    load_before = os.getloadavg()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    return {
        "method": method,
        "library": hp.library,
        "steps": steps,
        "untimed_steps": untimed,
        "updates": steps * hp.gradient_steps // hp.train_freq,
        "wall_s": round(wall, 3),
        "cpu_s": round(cpu, 3),
        "env_steps_per_s": round(steps / wall, 2),
        "env_steps_per_cpu_s": round(steps / cpu, 2),
        "loadavg_1min_before": round(load_before[0], 2),
        "loadavg_1min_after": round(os.getloadavg()[0], 2),
        "machine": machine_info(hp.library),
    }
