"""Offline learners for ActiveTrack data (IQL and behaviour cloning), with N seeds trained in
one vectorised JAX program.

Modules: config (hyper-parameters and run settings), networks (MLPs), losses (IQL terms),
learner (IQL update and the seed-vectorised training call), bc (behaviour cloning), registry
(the learners by name), data (loading and reward rescaling), task (the data set's task),
checkpoint (atomic npz), train (the run lifecycle), cli (`python -m iql train ...`).
"""

from iql.config import BCConfig, IQLConfig, RunSettings

__all__ = ["BCConfig", "IQLConfig", "RunSettings"]
