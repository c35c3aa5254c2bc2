"""OTR: optimal-transport reward labelling of unlabeled trajectories from expert demos."""

from otr.config import OTRConfig
from otr.labelling import (
    DatasetLabels,
    RewardOutput,
    TrajectoryLabels,
    compute_rewards,
    label_dataset,
    otr_rewards,
)
from otr.problem import LinearProblem, make_problem
from otr.sinkhorn import Sinkhorn, SinkhornOutput, coupling, log_domain
from otr.validation import InputError

__all__ = [
    "DatasetLabels",
    "InputError",
    "LinearProblem",
    "OTRConfig",
    "RewardOutput",
    "Sinkhorn",
    "SinkhornOutput",
    "TrajectoryLabels",
    "compute_rewards",
    "coupling",
    "label_dataset",
    "log_domain",
    "make_problem",
    "otr_rewards",
]
