"""Behaviour policies for the unlabeled dataset: degraded versions of the scripted expert."""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass

import numpy as np

from env.expert import ExpertConfig, expert_action
from env.task import TaskConfig


@dataclass(frozen=True)
class BehaviourSpec:
    """One behaviour policy: the expert with noise, lag, low gain, lapses, or pure chance.

    * ``noise``: std of Gaussian noise added to the expert's action (then clipped).
    * ``lag``: the expert acts on the observation this many steps old.
    * ``gain``: the expert's servo gain (the expert uses 0.5).
    * ``lapse``: probability per step of starting a lapse of ``lapse_steps`` random actions.
    * ``random``: ignore the expert; uniform random actions.
    """

    name: str
    noise: float = 0.0
    lag: int = 0
    gain: float = 0.5
    lapse: float = 0.0
    lapse_steps: int = 0
    random: bool = False

    def as_dict(self) -> dict:
        return asdict(self)


# The unlabeled mixture: (spec, number of trajectories). 100 trajectories in total.
MIXTURE: tuple[tuple[BehaviourSpec, int], ...] = (
    (BehaviourSpec("noisy-0.3", noise=0.3), 15),
    (BehaviourSpec("noisy-0.8", noise=0.8), 15),
    (BehaviourSpec("lagged-6", lag=6), 10),
    (BehaviourSpec("lagged-12", lag=12, noise=0.1), 10),
    (BehaviourSpec("sluggish-0.08", gain=0.08), 10),
    (BehaviourSpec("sluggish-0.03", gain=0.03, noise=0.2), 10),
    (BehaviourSpec("lapses", lapse=0.02, lapse_steps=25, noise=0.1), 15),
    (BehaviourSpec("random", random=True), 15),
)

# A medium regime: no behaviour within 0.1 of the expert's normalised return (0.95): the
# near-expert noisy behaviours and the lapses (up to 0.88) are left out.
MEDIUM: tuple[tuple[BehaviourSpec, int], ...] = (
    (BehaviourSpec("lagged-6", lag=6), 25),
    (BehaviourSpec("sluggish-0.08", gain=0.08), 25),
    (BehaviourSpec("sluggish-0.03", gain=0.03, noise=0.2), 20),
    (BehaviourSpec("lagged-12", lag=12, noise=0.1), 15),
    (BehaviourSpec("random", random=True), 15),
)

# A low regime: mostly random actions, frequent long lapses and heavy noise; what little
# tracking there is comes from the expert between lapses.
LOW: tuple[tuple[BehaviourSpec, int], ...] = (
    (BehaviourSpec("random", random=True), 40),
    (BehaviourSpec("lapses-heavy", lapse=0.05, lapse_steps=40, noise=0.3), 25),
    (BehaviourSpec("noisy-3.0", noise=3.0), 20),
    (BehaviourSpec("sluggish-0.01", gain=0.01, noise=0.3), 15),
)

# Named, versioned unlabeled mixtures (`env collect --mixture`). A mixture's name changes
# (v2, ...) whenever its specs or counts change, so a dataset name always means one recipe.
MIXTURES: dict[str, tuple[tuple[BehaviourSpec, int], ...]] = {
    "mixed-v1": MIXTURE,
    "medium-v1": MEDIUM,
    "low-v1": LOW,
}


class BehaviourPolicy:
    """A stateful policy for one episode, drawing its randomness from its own generator."""

    def __init__(self, spec: BehaviourSpec, task: TaskConfig, rng: np.random.Generator) -> None:
        self.spec, self.task, self.rng = spec, task, rng
        self.expert = ExpertConfig(gain=spec.gain)
        self.history: deque[np.ndarray] = deque(maxlen=spec.lag + 1)
        self.lapse_left = 0
        self.oracle_called = False  # whether SurRoL's oracle made the last action

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        spec, rng = self.spec, self.rng
        self.oracle_called = False
        if spec.random:
            return rng.uniform(-1.0, 1.0, 3).astype(np.float32)
        self.history.append(obs)
        if self.lapse_left == 0 and spec.lapse > 0 and rng.random() < spec.lapse:
            self.lapse_left = spec.lapse_steps
        if self.lapse_left > 0:
            self.lapse_left -= 1
            return rng.uniform(-1.0, 1.0, 3).astype(np.float32)
        action = expert_action(self.history[0], self.task, self.expert)[0]
        self.oracle_called = self.task.expert == "surrol"
        if spec.noise > 0:
            action = action + rng.normal(0.0, spec.noise, 3)
        return np.clip(action, -1.0, 1.0).astype(np.float32)
