"""The offline learners `python -m iql train` can run: one row each. A row's variants are the
`--variant` choices; the records of variant v of learner L name the method L if v == L, else
L-v (e.g. iql-true-reward)."""

from __future__ import annotations

from infra.learner import LearnerSpec, OfflineLearner
from iql.bc import BCLearner
from iql.config import BCConfig, IQLConfig
from iql.learner import IQLLearner

LEARNERS: dict[str, LearnerSpec] = {
    "iql": LearnerSpec(IQLConfig, IQLLearner, {"iql": "otr", "true-reward": "env"}),
    "bc": LearnerSpec(BCConfig, BCLearner, {"bc": "none"}),
}

# iql.data selects a data set's rewards by these names
_DATA_REWARDS = {"otr": "iql", "env": "true-reward", "none": "bc"}



def variants() -> dict[str, str]:
    """Every variant and the learner it belongs to, in registry order."""
    return {variant: name for name, spec in LEARNERS.items() for variant in spec.variants}


def learner_of(variant: str) -> str:
    """The learner of `variant`; ValueError for an unknown one."""
    found = variants()
    if variant not in found:
        raise ValueError(f"unknown variant {variant!r}; expected one of {tuple(found)}")
    return found[variant]


def learner_spec(variant: str) -> LearnerSpec:
    """The registry row of `variant`; ValueError for an unknown one."""
    return LEARNERS[learner_of(variant)]


def method_name(variant: str) -> str:
    """The method written into the records of `variant`."""
    learner = learner_of(variant)
    return learner if variant == learner else f"{learner}-{variant}"


def data_variant(variant: str) -> str:
    """The name under which iql.data loads the rewards `variant` trains on."""
    return _DATA_REWARDS[learner_spec(variant).variants[variant]]


def make_learner(variant: str, hp: object, steps: int, fast_compile: bool = False
                 ) -> OfflineLearner:
    """The learner of `variant` with hyper-parameters `hp` for a run of `steps` steps."""
    spec = learner_spec(variant)
    if type(hp) is not spec.config:
        raise TypeError(f"variant {variant!r} needs {spec.config.__name__}, got "
                        f"{type(hp).__name__}")
    return spec.make(hp, steps, fast_compile)
