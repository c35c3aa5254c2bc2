"""Gymnasium interface of ActiveTrack: one episode on top of the batched array maths."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from env import geometry as geo
from env.batched import BatchedActiveTrack
from env.task import ACT_DIM, TaskConfig


class ActiveTrackEnv(gym.Env):
    """Keep a moving red cube centred in the endoscope image of a 4-DoF ECM.

    Rendering (SAPIEN) is created lazily on the first `render()` call, so stepping needs
    no render device.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 7}

    def __init__(
        self,
        trajectory: str | None = None,
        render_mode: str | None = None,
        image_size: int = 256,
        task: TaskConfig | dict | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unsupported render_mode {render_mode!r}")
        if isinstance(image_size, bool) or not isinstance(image_size, int) or not (
                16 <= image_size <= 4096):
            raise ValueError(f"image_size must be an integer in [16, 4096], got {image_size!r}")
        if task is None:  # the square unless a trajectory is given
            task = TaskConfig(trajectory=trajectory or "square")  # type: ignore[arg-type]
        else:
            if isinstance(task, str):  # a named mode of env/modes.py
                from env.modes import MODES

                if task not in MODES:
                    raise ValueError(f"unknown task {task!r}; named tasks: {', '.join(MODES)}")
                task = MODES[task][0]
            elif isinstance(task, dict):  # as JSON holds it (a Minari dataset's env spec)
                from env.task_io import task_from_dict

                task = task_from_dict(task)
            if not isinstance(task, TaskConfig):
                raise ValueError(f"task must be a TaskConfig, its dict or a named task, got "
                                 f"{type(task).__name__}")
            if trajectory is not None and trajectory != task.trajectory:
                raise ValueError(f"trajectory={trajectory!r} conflicts with the task's "
                                 f"trajectory {task.trajectory!r}; give one of them")
        self.task = task
        self.render_mode = render_mode
        self.image_size = image_size
        low, high = task.obs_bounds
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), dtype=np.float32)
        self.sim = BatchedActiveTrack(1, task)
        self._renderer: Any = None
        self._running: bool | None = None  # None: never reset; False: the episode ended

    def _info(self, state: dict[str, np.ndarray]) -> dict[str, Any]:
        return {
            "cube_uv": state["uv"][0].copy(),
            "in_view": bool(state["in_view"][0]),
            "misorientation": float(state["theta"][0]),
            "aim_point": geo.aim_point(
                state["eye"], state["rotation"][:, :, 2], self.task.cube_height
            )[0],
            "episode_seed": int(self.sim.seeds[0]),
        }

    def aim_point(self) -> np.ndarray:
        """Where the optical axis meets the cube's plane (world xyz)."""
        return self.sim.aim_points()[0]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode. With `seed`, the episode is the one that seed defines."""
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        self.sim.reset(np.array([episode_seed]))
        self._running = True
        state = self.sim.observe()
        return state["obs"][0], self._info(state)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One step. ResetNeeded before `reset` and after the episode has ended (the
        Gymnasium convention: the caller resets); ValueError for a NaN or infinite action."""
        if not self._running:
            when = "before reset" if self._running is None else "after the episode ended"
            raise ResetNeeded(f"step called {when}; call reset() first")
        action = np.asarray(action)
        if action.size != ACT_DIM:
            raise ValueError(f"action must have {ACT_DIM} entries, got shape {action.shape}")
        obs, r, terminated, truncated, state = self.sim.step(action[None])
        self._running = not (terminated[0] or truncated[0])
        return obs[0], float(r[0]), bool(terminated[0]), bool(truncated[0]), self._info(state)

    def render(self) -> np.ndarray | None:
        """The endoscope view as an RGB uint8 image (square, `image_size` pixels)."""
        if self.render_mode is None:
            return None
        return self.renderer.endoscope_rgb(self.sim, 0)

    def render_third_person(self, width: int = 640, height: int = 480) -> np.ndarray:
        """An outside view of the whole scene as an RGB uint8 image."""
        return self.renderer.third_person_rgb(self.sim, 0, width, height)

    @property
    def renderer(self) -> Any:
        if self._renderer is None:
            from env.scene import SceneRenderer

            self._renderer = SceneRenderer(self.task, self.image_size)
        return self._renderer

    def close(self) -> None:
        self._renderer = None
