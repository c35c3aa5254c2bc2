"""Log one episode of any policy to a rerun `.rrd` file.

Per step: the endoscope image, the reward, the action, the cube's position and the camera's
aim point on the cube plane; the paths so far are drawn as line strips in a 3-D view.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from env.evaluation import SingleEpisode
from env.expert import ExpertPolicy
from env.task import TaskConfig
from infra.atomic import temporary_beside

Policy = Callable[[np.ndarray], np.ndarray]


def reference_policy(name: str, task: TaskConfig, seed: int = 0) -> Policy:
    """Single-observation policies: 'expert', 'zero' or 'random' (uniform in [-1, 1]).

    The random policy draws 3 numbers from `default_rng(seed)` per call; under the shared
    evaluation protocol it is seeded with the run seed and called once per observation,
    episode after episode (see `evaluated_episode_policy`).
    """
    if name == "expert":
        return ExpertPolicy(task)
    if name == "zero":
        return lambda obs: np.zeros(3, dtype=np.float32)
    if name == "random":
        rng = np.random.default_rng(seed)
        return lambda obs: rng.uniform(-1.0, 1.0, 3).astype(np.float32)
    raise ValueError(f"unknown policy {name!r}")


def evaluated_episode_policy(name: str, task: TaskConfig, run_seed: int, n_episodes: int,
                             episode: int) -> Policy:
    """The actions that policy `name` takes in evaluation episode `episode` of run `run_seed`.

    The evaluation of a reference policy (baselines.reference) steps `n_episodes` episodes
    together and asks `reference_policy(name, task, seed=run_seed)` for one action per
    episode at every step, finished episodes included. Replaying episode J therefore means
    making the same calls and keeping the J-th: for the random policy the draws depend on
    `n_episodes` and J; the expert and zero policies depend on the observation only.
    """
    if not 0 <= episode < n_episodes:
        raise ValueError(f"episode {episode} is not one of {n_episodes} evaluation episodes")
    base = reference_policy(name, task, seed=run_seed)
    if name != "random":
        return base

    def act(obs: np.ndarray) -> np.ndarray:
        actions = [base(obs) for _ in range(n_episodes)]
        return actions[episode]

    return act


def scene_renderer(task: TaskConfig, image_size: int) -> Any:
    """A SceneRenderer; OSError (one line) when no Vulkan render device can be used."""
    try:
        from env.scene import SceneRenderer

        return SceneRenderer(task, image_size)
    except Exception as error:  # SAPIEN raises RuntimeError (or ImportError) without Vulkan
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise OSError(f"cannot render: no usable Vulkan device ({first})") from None


def record_episode(
    policy: Policy,
    episode_seed: int,
    out: str | Path,
    *,
    task: TaskConfig | None = None,
    image_size: int = 128,
    name: str = "policy",
) -> dict:
    """Run one episode with `policy`, log it to `out` (written atomically) and summarise it."""
    task = task or TaskConfig()
    renderer = scene_renderer(task, image_size)  # before any file is made
    try:
        import rerun as rr
    except ImportError as error:
        raise OSError(f"cannot record: the rerun package is unavailable ({error})") from None

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_beside(out)  # renamed onto `out` once the recording is complete
    episode = SingleEpisode(policy, episode_seed, task)
    sim = episode.sim
    rec = rr.RecordingStream("activetrack", recording_id=f"{name}-{episode_seed}")
    rec.save(str(tmp))
    rec.log("world/table", rr.Boxes3D(centers=[[0.05, 0, -0.005]], half_sizes=[[1.2, 1.0, 0.005]]),
            static=True)  # fmt: skip
    cube_path: list[np.ndarray] = []
    aim_path: list[np.ndarray] = []
    total, step = 0.0, 0

    def log_state() -> None:
        cube, aim = sim.cube_position()[0], sim.aim_points()[0]
        cube_path.append(cube)
        if np.all(np.isfinite(aim)):
            aim_path.append(aim)
        rec.log("endoscope", rr.Image(renderer.endoscope_rgb(sim, 0)))
        rec.log("world/cube", rr.Points3D([cube], colors=[[230, 25, 75]], radii=0.02))
        blue, red = [[0, 90, 255]], [[255, 0, 0]]
        rec.log("world/cube_path", rr.LineStrips3D([np.array(cube_path)], colors=blue))
        if aim_path:
            rec.log("world/aim", rr.Points3D([aim_path[-1]], colors=red, radii=0.01))
            rec.log("world/aim_path", rr.LineStrips3D([np.array(aim_path)], colors=red))

    try:
        rec.set_time("step", sequence=step)
        log_state()
        for transition in episode:
            total += transition.reward
            step += 1
            rec.set_time("step", sequence=step)
            rec.log("reward", rr.Scalars(transition.reward))
            for axis, value in zip(("pan", "tilt", "insertion"), transition.action, strict=True):
                rec.log(f"action/{axis}", rr.Scalars(float(value)))
            log_state()
        rec.flush()
        rec.disconnect()
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return {"length": step, "return": total}
