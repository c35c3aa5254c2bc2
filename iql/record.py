"""Rerun recordings of a trained run's policies at the steps whose actors were kept
(OUT/policies/step_<k>.npz: by default the first, middle and last evaluation)."""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

from iql import checkpoint
from iql import networks as nets
from iql.registry import learner_spec, make_learner
from iql.task import task_from_dict
from iql.train import POLICIES_DIR, read_run_settings

_STEP_FILE = re.compile(r"step_(\d{8})\.npz")


def policy_steps(run: str | os.PathLike) -> list[int]:
    """Training steps whose actor parameters `run` kept, ascending."""
    folder = Path(run) / POLICIES_DIR
    if not folder.is_dir():
        return []
    return sorted(int(m.group(1)) for p in folder.iterdir() if (m := _STEP_FILE.fullmatch(p.name)))


def load_actors(run: str | os.PathLike, step: int) -> tuple[nets.Params, list[int], dict]:
    """The stacked actor parameters of every seed of `run` at `step`, the seeds, the settings."""
    run = Path(run)
    settings = read_run_settings(run)
    seeds = [int(s) for s in settings["seeds"]]
    path = run / POLICIES_DIR / f"step_{step:08d}.npz"
    if not path.is_file():
        raise ValueError(f"run {run} kept no policy at step {step} "
                         f"(kept: {policy_steps(run) or 'none'})")
    learner = settings["learner"]
    hp = learner_spec(learner).config.from_dict(settings["hyperparameters"])
    fit = make_learner(learner, hp, settings["run"]["steps"])
    template = fit.policy_params(fit.init(seeds, settings["obs_dim"], settings["act_dim"]))
    actors, meta = checkpoint.load(path, template)
    if meta.get("step") != step or meta.get("seeds") != seeds:
        raise ValueError(f"{path} holds step {meta.get('step')} seeds {meta.get('seeds')}, "
                         f"expected step {step} seeds {seeds}")
    return actors, seeds, settings


def single_policy(actors: nets.Params, index: int) -> Callable[[np.ndarray], np.ndarray]:
    """Deterministic policy of the `index`-th stacked seed, for one observation at a time."""
    params = jax.tree_util.tree_map(lambda x: x[index], actors)
    act = jax.jit(nets.deterministic_action)

    def policy(obs: np.ndarray) -> np.ndarray:
        return np.asarray(act(params, np.asarray(obs, np.float32)[None]))[0]

    return policy


def record_run(run: str | os.PathLike, out_dir: str | os.PathLike, seed: int, episodes: int,
               image_size: int = 128) -> list[Path]:
    """Record `episodes` evaluation episodes of `seed` at every kept step of `run` to
    OUT_DIR/step_<k>_seed<s>_ep<j>.rrd; the episodes are the run's own evaluation episodes."""
    from env.record import record_episode
    from env.seeds import evaluation_seeds

    steps = policy_steps(run)
    if not steps:
        raise ValueError(f"run {run} kept no policies (no {POLICIES_DIR}/ folder)")
    written = []
    for step in steps:
        actors, seeds, settings = load_actors(run, step)
        task = task_from_dict(settings["task"])
        if seed not in seeds:
            raise ValueError(f"seed {seed} is not one of the run's seeds {seeds}")
        policy = single_policy(actors, seeds.index(seed))
        for j, episode_seed in enumerate(evaluation_seeds(seed, episodes)):
            out = Path(out_dir) / f"step_{step:08d}_seed{seed}_ep{j}.rrd"
            summary = record_episode(policy, int(episode_seed), out, task=task,
                                     image_size=image_size,
                                     name=f"{settings['learner']}-{settings['rewards']}-step{step}-seed{seed}")
            print(f"{out}: {summary['length']} steps, return {summary['return']:.1f}")
            written.append(out)
    return written
