"""Implicit Q-Learning (IQL) for offline ActiveTrack data, with N seeds trained in one
vectorised JAX program.

Modules: config (hyper-parameters), networks (MLPs), losses (IQL terms), learner (update and
seed-vectorised training call), data (loading and reward rescaling), checkpoint (atomic npz),
train (evaluation, records, resume), cli (`python -m iql train ...`).
"""

from iql.config import VARIANTS, IQLConfig

__all__ = ["VARIANTS", "IQLConfig"]
