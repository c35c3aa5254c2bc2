"""The offline learners `python -m iql train` can run, one row each, and the variants."""

from __future__ import annotations

from infra.learner import LearnerSpec, OfflineLearner
from iql.bc import BCLearner
from iql.config import VARIANT_LEARNER, BCConfig, IQLConfig
from iql.learner import IQLLearner

LEARNERS: dict[str, LearnerSpec] = {
    "iql": LearnerSpec(IQLConfig, IQLLearner),
    "bc": LearnerSpec(BCConfig, BCLearner),
}

# the method name written into the records of each variant
METHOD_NAMES = {"iql": "iql", "bc": "bc", "true-reward": "iql-true-reward"}


def make_learner(variant: str, hp: object, steps: int, fast_compile: bool = False
                 ) -> OfflineLearner:
    """The learner of `variant` with hyper-parameters `hp` for a run of `steps` steps."""
    spec = LEARNERS[VARIANT_LEARNER[variant]]
    if type(hp) is not spec.config:
        raise TypeError(f"variant {variant!r} needs {spec.config.__name__}, got "
                        f"{type(hp).__name__}")
    return spec.make(hp, steps, fast_compile)
