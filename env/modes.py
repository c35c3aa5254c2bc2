"""Named task modes and their trivial-policy statistics (`python -m env trivial`).

For every mode, the task's expert, the zero action and uniform random actions run on the
same seeded episodes (the first `episodes` evaluation episodes of run seed 0,
`env.seeds.evaluation_seeds(0, n)`). Each episode's return is scored on both reward
scales: the paper's formula and SurRoL's code; the mode's own reward is the one it trains
on. Survival (full-length fraction, mean length) does not depend on the scale.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from env.batched import BatchedActiveTrack
from env.expert import ExpertConfig, expert_action
from env.seeds import evaluation_seeds
from env.task import TaskConfig, reward, surrol_reward
from infra.atomic import save_json, save_text

SURROL = dict(reward="surrol", termination="surrol", expert="surrol", observation="surrol",
              roll="surrol")
MODES: dict[str, tuple[TaskConfig, str]] = {
    "square": (TaskConfig(), "our square (side 0.45 m, 1.2 cm/step), the paper's reward"),
    "authors_square": (TaskConfig(trajectory="authors_square"),
                       "the authors' square with our reward, termination, expert and roll"),
    "authors": (TaskConfig(trajectory="authors_square", **SURROL),
                "the authors' configuration: their square, SurRoL's reward, termination, "
                "oracle, observation and roll correction"),
    "spline": (TaskConfig(trajectory="spline"), "SurRoL's spline, our mechanics"),
    "spline_surrol": (TaskConfig(trajectory="spline", start="first", **SURROL),
                      "faithful SurRoL: the spline from sample 1 with SurRoL's reward, "
                      "visible-pixel termination, oracle, observation and roll correction"),
}
POLICIES = ("expert", "zero", "random")
RANDOM_SEED = 0


def trivial_rollout(task: TaskConfig, policy: str, seeds: np.ndarray) -> dict[str, np.ndarray]:
    """Returns on both scales and lengths of `policy` on one episode per seed."""
    n = len(seeds)
    sim = BatchedActiveTrack(n, task)
    obs = sim.reset(seeds)
    rng = np.random.default_rng(RANDOM_SEED)
    config = ExpertConfig()
    oracle = np.full(n, policy == "expert" and task.expert == "surrol")
    returns = {"paper": np.zeros(n), "surrol": np.zeros(n)}
    lengths = np.zeros(n, dtype=np.int64)
    uses_wz = "surrol" in (task.reward, task.observation, task.roll)
    while sim.active.any():
        running = sim.active.copy()
        if policy == "expert":
            actions = expert_action(obs, task, config)
        elif policy == "zero":
            actions = np.zeros((n, 3), dtype=np.float32)
        else:
            actions = rng.uniform(-1.0, 1.0, (n, 3)).astype(np.float32)
        if not uses_wz:  # w_z for the SurRoL scale only; the task itself never reads it
            sim.update_wz(running, oracle)
        obs, _, _, _, state = sim.step(actions, oracle)
        scales = {"paper": reward(state["point"], state["theta"], task.misorientation_weight),
                  "surrol": surrol_reward(state["point"], sim.wz)}
        for name, r in scales.items():
            returns[name] += np.where(running, r, 0.0)
        lengths += running
    return {"paper": returns["paper"], "surrol": returns["surrol"], "lengths": lengths}


def _stats(result: dict[str, np.ndarray], max_steps: int) -> dict[str, float]:
    out: dict[str, float] = {}
    for scale in ("paper", "surrol"):
        normalised = result[scale] / max_steps
        out[f"{scale}_mean"] = round(float(normalised.mean()), 4)
        out[f"{scale}_std"] = round(float(normalised.std()), 4)
    out["full_length"] = round(float((result["lengths"] >= max_steps).mean()), 4)
    out["mean_length"] = round(float(result["lengths"].mean()), 2)
    return out


def trivial_table(episodes: int = 100) -> dict:
    """Statistics of every (mode, policy) pair on `episodes` seeded episodes."""
    seeds = evaluation_seeds(0, episodes)
    table: dict = {"episodes": episodes, "episode_seeds": f"{seeds[0]}-{seeds[-1]}",
                   "random_policy_seed": RANDOM_SEED, "modes": {}}
    for name, (task, description) in MODES.items():
        rows = {p: _stats(trivial_rollout(task, p, seeds), task.max_steps) for p in POLICIES}
        table["modes"][name] = {"description": description, "task": task.options(),
                                "policies": rows}
    return table


def markdown(table: dict) -> str:
    """The table as markdown: the mode's own scale first, the other in brackets."""
    lines = [f"Trivial policies over {table['episodes']} seeded episodes (seeds "
             f"{table['episode_seeds']}); normalised return mean ± std on the mode's reward "
             "scale, the other scale in brackets.", "",
             "| mode | policy | normalised return | [other scale] | full-length | mean length |",
             "|---|---|---|---|---|---|"]
    for name, mode in table["modes"].items():
        own = mode["task"]["reward"]
        other = "surrol" if own == "paper" else "paper"
        for policy, s in mode["policies"].items():
            lines.append(
                f"| {name} | {policy} | {s[f'{own}_mean']:.3f} ± {s[f'{own}_std']:.3f} ({own}) "
                f"| {s[f'{other}_mean']:.3f} ± {s[f'{other}_std']:.3f} ({other}) "
                f"| {s['full_length']:.2f} | {s['mean_length']:.1f} |")
    return "\n".join(lines) + "\n"


def write_trivial_table(out: str | Path, episodes: int = 100) -> list[Path]:
    """Write trivial.json and trivial.md into `out` (each atomically)."""
    out = Path(out)
    table = trivial_table(episodes)
    save_json(out / "trivial.json", table)
    save_text(out / "trivial.md", markdown(table))
    return [out / "trivial.json", out / "trivial.md"]
