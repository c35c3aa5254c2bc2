"""Reference policies (zero action, uniform random, scripted expert) under the same protocol.

Each (policy, seed) is one step-0 record in OUT/<policy>/seed<k>.jsonl, on the same held-out
episodes a trained run of that seed is evaluated on. The random policy's generator is seeded
with the run seed, so its scores are reproducible.
"""

from __future__ import annotations

import time
from pathlib import Path

from baselines.evaluation import evaluate, evaluate_final, per_observation
from env.evaluation import eval_record, write_final_record
from env.record import reference_policy
from env.task import TaskConfig
from infra.atomic import atomic_open, save_json
from infra.jsonl import dumps
from infra.machine import machine_info
from infra.paths import FINAL_SUFFIX

REFERENCE_POLICIES = ("zero", "random", "expert")


def reference_record(name: str, seed: int, episodes: int, task: TaskConfig,
                     final: bool = False) -> dict:
    """The shared-schema record of policy `name` on the evaluation episodes of `seed` (with
    `final`, on the final evaluation's episodes, env.seeds.final_seeds)."""
    if name not in REFERENCE_POLICIES:
        raise ValueError(f"unknown reference policy {name!r}; expected one of {REFERENCE_POLICIES}")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    single = reference_policy(name, task, seed=seed)
    oracle = bool(getattr(single, "oracle_called", False))
    result = (evaluate_final if final else evaluate)(per_observation(single), seed, episodes,
                                                     task, oracle=oracle)
    return eval_record(
        name, seed, 0, result.returns, result.lengths, max_steps=task.max_steps,
        wall_s=round(time.perf_counter() - wall0, 3),
        cpu_s=round(time.process_time() - cpu0, 3), device="cpu", **result.other_scale_fields(),
    )  # fmt: skip


def write_reference(name: str, seed: int, out: Path, episodes: int, task: TaskConfig,
                    final_episodes: int = 0) -> dict:
    """Evaluate `name` for `seed` and write its record to OUT/<name>/seed<k>.jsonl (atomic), and
    the machine it ran on to OUT/<name>/seed<k>.provenance.json beside it; with
    `final_episodes`, also its record on that many final-evaluation episodes to
    OUT/<name>/seed<k>.final.jsonl, as a trained run's final evaluation."""
    record = reference_record(name, seed, episodes, task)
    with atomic_open(Path(out) / name / f"seed{seed}.jsonl", "w") as handle:
        handle.write(dumps(record) + "\n")
    if final_episodes:
        write_final_record(Path(out) / name / f"seed{seed}{FINAL_SUFFIX}",
                           reference_record(name, seed, final_episodes, task, final=True))
    save_json(Path(out) / name / f"seed{seed}.provenance.json",
              {"time": {"wall_s": record["wall_s"], "cpu_s": record["cpu_s"]},
               "machine": machine_info(("numpy", "gymnasium"), device="cpu")})
    return record
