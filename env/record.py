"""Log one episode of any policy to a rerun `.rrd` file.

Per step: the endoscope image, the reward, the action, the cube's position and the camera's
aim point on the cube plane; the paths so far are drawn as line strips in a 3-D view.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from env.batched import BatchedActiveTrack
from env.expert import ExpertConfig, expert_action
from env.task import TaskConfig

Policy = Callable[[np.ndarray], np.ndarray]


def reference_policy(name: str, task: TaskConfig, seed: int = 0) -> Policy:
    """Single-observation policies: 'expert', 'zero' or 'random' (uniform in [-1, 1])."""
    if name == "expert":
        config = ExpertConfig()
        return lambda obs: expert_action(obs, task, config)[0]
    if name == "zero":
        return lambda obs: np.zeros(3, dtype=np.float32)
    if name == "random":
        rng = np.random.default_rng(seed)
        return lambda obs: rng.uniform(-1.0, 1.0, 3).astype(np.float32)
    raise ValueError(f"unknown policy {name!r}")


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
    import rerun as rr

    from env.scene import SceneRenderer

    task = task or TaskConfig()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    renderer = SceneRenderer(task, image_size)
    sim = BatchedActiveTrack(1, task)
    obs = sim.reset(np.array([episode_seed]))[0]
    rec = rr.RecordingStream("activetrack", recording_id=f"{name}-{episode_seed}")
    rec.save(str(tmp))
    rec.log("world/table", rr.Boxes3D(centers=[[0.05, 0, -0.005]], half_sizes=[[1.2, 1.0, 0.005]]),
            static=True)  # fmt: skip
    cube_path: list[np.ndarray] = []
    aim_path: list[np.ndarray] = []
    total, step = 0.0, 0
    try:
        while True:
            rec.set_time("step", sequence=step)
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
            if not sim.active[0]:
                break
            action = np.asarray(policy(obs), dtype=np.float32).reshape(3)
            obs_next, reward, _, _, _ = sim.step(action[None])
            obs = obs_next[0]
            total += float(reward[0])
            step += 1
            rec.set_time("step", sequence=step)
            rec.log("reward", rr.Scalars(float(reward[0])))
            for axis, value in zip(("pan", "tilt", "insertion"), action, strict=True):
                rec.log(f"action/{axis}", rr.Scalars(float(value)))
        rec.flush()
        rec.disconnect()
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return {"length": step, "return": total}
