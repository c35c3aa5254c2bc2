"""SAPIEN replica of SurRoL's ActiveTrack task (array-maths fast path, SAPIEN rendering)."""

from gymnasium.envs.registration import register, registry

from env.batched import BatchedActiveTrack
from env.gym_env import ActiveTrackEnv
from env.task import OBS_DIM, OBS_NAMES, TaskConfig

ENV_ID = "ActiveTrack-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="env.gym_env:ActiveTrackEnv", max_episode_steps=500)

__all__ = ["ENV_ID", "OBS_DIM", "OBS_NAMES", "ActiveTrackEnv", "BatchedActiveTrack", "TaskConfig"]
