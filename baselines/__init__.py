"""SAC and DDPG baselines (stable-baselines3) and reference policies on ActiveTrack.

Every method is evaluated with the shared protocol of `env.evaluation` and writes records of
its schema; see `python -m baselines --help`.
"""

from baselines.config import DDPGConfig, RunSettings, SACConfig, default_hyperparameters

__all__ = ["DDPGConfig", "RunSettings", "SACConfig", "default_hyperparameters"]
