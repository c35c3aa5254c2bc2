"""Synthetic data sets, a fake evaluation backend and a tiny config for the IQL tests."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from env.evaluation import eval_record, evaluation_seeds, final_seeds
from iql import learner, train
from iql.config import BCConfig, IQLConfig, RunSettings
from iql.registry import learner_spec
from iql.train import EvalBackend

OBS_DIM, ACT_DIM = 15, 3


@dataclass(frozen=True)
class Tiny:
    """A learner and its reward source with its hyper-parameters and run settings; other
    attributes are looked up on the run settings, then on the hyper-parameters."""

    learner: str
    rewards: str
    hp: BCConfig
    run: RunSettings

    @property
    def setup(self) -> learner.Setup:
        return learner.Setup(self.hp, self.run.steps, self.run.fast_compile)

    def __getattr__(self, name: str):
        for part in (self.run, self.hp):
            if hasattr(part, name):
                return getattr(part, name)
        raise AttributeError(name)


def tiny_config(**kw) -> Tiny:
    base = dict(hidden_dims=(16, 16), batch_size=32, steps=40, eval_every=20, eval_episodes=2,
                keep_paths=1, updates_per_call=10, fast_compile=True)
    base.update(kw)
    learner = base.pop("learner", "iql")
    rewards = base.pop("rewards", learner_spec(learner).rewards[0])
    hp_cls = learner_spec(learner).config
    hp_names = {f.name for f in dataclasses.fields(hp_cls)}
    run_names = {f.name for f in dataclasses.fields(RunSettings)}
    unknown = set(base) - hp_names - run_names - {f.name for f in dataclasses.fields(IQLConfig)}
    assert not unknown, unknown
    return Tiny(learner, rewards, hp_cls(**{k: v for k, v in base.items() if k in hp_names}),
                RunSettings(**{k: v for k, v in base.items() if k in run_names}))


def train_tiny(cfg: Tiny, data, seeds, out, backend, **kw) -> dict:
    """iql.train.train with the parts of `cfg`."""
    return train.train(cfg.learner, cfg.rewards, cfg.hp, cfg.run, data, seeds, out, backend,
                       **kw)


def synthetic_arrays(n_episodes: int = 6, length: int = 20, seed: int = 0,
                     obs_dim: int = OBS_DIM) -> dict[str, np.ndarray]:
    """Episodes in the env/otr .npz format; odd episodes end on a terminal, even ones on a
    time-out."""
    rng = np.random.default_rng(seed)
    cols: dict[str, list] = {k: [] for k in ("observations", "actions", "next_observations",
                                              "terminals", "timeouts", "episode_ids",
                                              "env_rewards", "rewards")}
    for ep in range(n_episodes):
        obs = rng.normal(size=(length + 1, obs_dim)).astype(np.float32)
        cols["observations"].append(obs[:-1])
        cols["next_observations"].append(obs[1:])
        cols["actions"].append(rng.uniform(-1, 1, (length, ACT_DIM)).astype(np.float32))
        term = np.zeros(length, bool)
        tout = np.zeros(length, bool)
        (term if ep % 2 else tout)[-1] = True
        cols["terminals"].append(term)
        cols["timeouts"].append(tout)
        cols["episode_ids"].append(np.full(length, ep, np.int64))
        cols["env_rewards"].append(rng.uniform(0, 1, length).astype(np.float32))
        cols["rewards"].append(rng.uniform(-1, 0, length).astype(np.float32))
    return {k: np.concatenate(v) for k, v in cols.items()}


def write_npz(path: Path, arrays: dict[str, np.ndarray], drop: tuple[str, ...] = ()) -> Path:
    np.savez(path, **{k: v for k, v in arrays.items() if k not in drop})
    return path


@dataclass
class FakeResult:
    returns: np.ndarray
    lengths: np.ndarray
    max_steps: int
    paths: list = field(default_factory=list)

    @property
    def normalized(self) -> np.ndarray:
        return self.returns / self.max_steps


@dataclass
class FakeRollout:
    """A 5-step deterministic 'environment' whose return depends on the policy's actions."""

    steps: int = 5
    fail_at_call: int | None = None  # raise on this call (simulates a kill)
    calls: int = 0

    def __call__(self, policy, episode_seeds, *, keep_paths: int = 0, task=None) -> FakeResult:
        self.calls += 1
        if self.fail_at_call is not None and self.calls == self.fail_at_call:
            raise KeyboardInterrupt("simulated kill")
        seeds = np.asarray(episode_seeds)
        g, e = seeds.shape
        returns = np.zeros((g, e))
        aims = []
        for t in range(self.steps):
            obs = np.stack([[np.random.default_rng([int(s), t]).normal(size=OBS_DIM)
                             for s in row] for row in seeds]).astype(np.float32)
            act = np.asarray(policy(obs))
            assert act.shape == (g, e, ACT_DIM)
            assert np.all(np.abs(act) <= 1.0)
            returns += 1.0 - np.mean(np.abs(act - 0.5), axis=-1)
            aims.append(act[..., :2])
        aims = np.stack(aims, axis=2)  # [G, E, T, 2]
        paths = [[{"cube_xy": np.zeros((self.steps, 2)), "aim_xy": aims[i, j]}
                  for j in range(min(keep_paths, e))] for i in range(g)] if keep_paths else []
        return FakeResult(returns, np.full((g, e), self.steps, np.int64), self.steps, paths)


def fake_backend(**kw) -> EvalBackend:
    return EvalBackend(FakeRollout(**kw), evaluation_seeds, eval_record, final_seeds)
