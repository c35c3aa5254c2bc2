"""The offline learners `python -m iql train --learner <name>` can run: one row each, with the
reward sources it trains on (contract.dataset.REWARD_SOURCES; the first is its default)."""

from __future__ import annotations

from infra.learner import LearnerSpec, OfflineLearner
from iql.bc import BCLearner
from iql.config import BCConfig, IQLConfig, TD3BCConfig
from iql.learner import IQLLearner
from iql.td3bc import TD3BCLearner

LEARNERS: dict[str, LearnerSpec] = {
    "iql": LearnerSpec(IQLConfig, IQLLearner, ("labels", "true")),
    "bc": LearnerSpec(BCConfig, BCLearner, ("none",)),
    "td3bc": LearnerSpec(TD3BCConfig, TD3BCLearner, ("labels", "true")),
}


def learner_spec(learner: str) -> LearnerSpec:
    """The registry row of `learner`; ValueError for an unknown one."""
    if learner not in LEARNERS:
        raise ValueError(f"unknown learner {learner!r}; expected one of {tuple(LEARNERS)}")
    return LEARNERS[learner]


def check_rewards(learner: str, rewards: str) -> None:
    """ValueError unless `learner` trains on reward source `rewards`."""
    accepted = learner_spec(learner).rewards
    if rewards not in accepted:
        raise ValueError(f"learner {learner} trains on {', '.join(accepted)} rewards, not "
                         f"{rewards!r}")


def make_learner(learner: str, hp: object, steps: int, fast_compile: bool = False
                 ) -> OfflineLearner:
    """`learner` with hyper-parameters `hp` for a run of `steps` steps."""
    spec = learner_spec(learner)
    if type(hp) is not spec.config:
        raise TypeError(f"learner {learner!r} needs {spec.config.__name__}, got "
                        f"{type(hp).__name__}")
    return spec.make(hp, steps, fast_compile)
