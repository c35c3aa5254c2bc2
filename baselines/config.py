"""Every SAC / DDPG hyper-parameter and run setting, one frozen dataclass each; each field's
metadata holds its help text and bounds, from which the command line is derived and against
which every value is checked (NaN and infinity are always refused).

Defaults are stable-baselines3 2.9's own defaults, except DDPG's exploration noise (SB3 adds
none unless asked; we use Gaussian noise with sigma 0.1, as SB3's docs and RL Zoo do). The
replay buffer is capped at the run's step budget, which changes nothing but its size.

`library` picks the implementation: stable-baselines3 (torch, the default) or sbx, the SB3
authors' JAX port of the same algorithms, which runs the same training loop, replay buffer,
exploration and observation normaliser (it subclasses SB3's off-policy algorithm) with the
networks and updates in JAX. What differs is the numerics: the networks' initialisation
(flax's LeCun-normal kernels, zero biases, against torch's uniform fan-in ones), the random
streams of the updates (JAX keys) and the floating-point order of the updates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from env.seeds import BLOCK, FINAL_OFFSET
from env.task import ACT_DIM, TASK_OPTIONS, TaskConfig
from infra.cli import check_fields, settings_fields
from infra.cli import option_field as _f  # a field with its help and bounds
from infra.run import check_evaluation_count, check_final_episodes

METHODS = ("sac", "ddpg")
ACTIVATIONS = ("relu", "tanh")
LIBRARIES = ("sb3", "sbx")


def _activation(name: str, library: str) -> Any:
    """The hidden activation: a torch module class for SB3, a flax function for sbx."""
    if library == "sbx":
        import flax.linen

        return {"relu": flax.linen.relu, "tanh": flax.linen.tanh}[name]
    from torch import nn

    return {"relu": nn.ReLU, "tanh": nn.Tanh}[name]


def _replay_size(buffer_size: int, steps: int) -> int:
    # A buffer of at least `steps` transitions never wraps during the run, so it stores and
    # samples exactly what SB3's 1e6 default would; for 100k steps, memory and checkpoints
    # are 10x smaller.
    return min(buffer_size, steps)



def _check_auto_or_float(name: str, value: str, low: float, positive: bool) -> None:
    """SB3 takes "auto", "auto_<initial value>" (ent_coef only) or a number as a string."""
    text = value[5:] if positive and value.startswith("auto_") else value
    if text == "auto":
        return
    try:
        number = float(text)
    except ValueError:
        raise ValueError(f"{name} must be 'auto' or a number, got {value!r}") from None
    if not math.isfinite(number) or (positive and number <= low):
        raise ValueError(f"{name} must be {'a positive' if positive else 'a finite'} number "
                         f"or 'auto', got {value!r}")


def _check_common(config: SACConfig | DDPGConfig) -> None:
    check_fields(config)
    if not config.net_arch or min(config.net_arch) <= 0 or max(config.net_arch) > 8192:
        raise ValueError(f"net_arch must be layer sizes in [1, 8192], got {config.net_arch}")


_MAX = 10**9
_LR = {"low": 0.0, "high": 1.0, "open_low": True}


@dataclass(frozen=True)
class OffPolicyConfig:
    """The hyper-parameters SB3's SAC and DDPG share, with SB3's defaults; each algorithm's
    class below restates the fields whose default differs."""

    learning_rate: float = _f(3e-4, "Adam rate", **_LR)
    buffer_size: int = _f(1_000_000, "replay capacity (capped at the run's steps)",
                          low=1, high=_MAX)
    learning_starts: int = _f(100, "uniform random actions (and no updates) before this step",
                              low=0, high=_MAX)
    batch_size: int = _f(256, "transitions per update", low=1, high=1 << 16)
    tau: float = _f(0.005, "Polyak rate of the target networks", low=0.0, high=1.0,
                    open_low=True)
    gamma: float = _f(0.99, "discount factor", low=0.0, high=1.0)
    train_freq: int = _f(1, "env steps between updates", low=1, high=_MAX)
    gradient_steps: int = _f(1, "updates per train_freq", low=1, high=10_000)
    net_arch: tuple[int, ...] = _f((256, 256), "hidden layer sizes of actor and each critic")
    activation: str = _f("relu", "hidden activation", choices=ACTIVATIONS)
    n_critics: int = _f(2, "critics (clipped double Q)", low=1, high=10)
    handle_timeout_termination: bool = _f(True, "bootstrap through time-limit truncations")
    # Observation normalisation (SB3's VecNormalize: running mean and variance of the
    # training observations, frozen for evaluation; rewards are left as they are). Off by
    # default, as in SB3; the DEX configuration of experiments.toml turns it on.
    normalize_observations: bool = _f(False, "standardise observations by their running "
                                             "mean and variance", omit_at_default=True)
    observation_clip: float = _f(5.0, "clip of the standardised observations", low=0.0,
                                 high=1e6, open_low=True, omit_at_default=True)
    observation_epsilon: float = _f(1e-8, "added to the running variance (1e-4: a std "
                                          "floor of 0.01)", low=0.0, high=1.0,
                                    omit_at_default=True)
    library: str = _f("sb3", "implementation: sb3 (stable-baselines3, torch) or sbx (its JAX "
                             "port)", choices=LIBRARIES, omit_at_default=True)

    def __post_init__(self) -> None:
        _check_common(self)

    def normalizer_kwargs(self) -> dict[str, Any] | None:
        """Keyword arguments of SB3's VecNormalize, or None without normalisation."""
        if not self.normalize_observations:
            return None
        return {"norm_obs": True, "norm_reward": False, "clip_obs": self.observation_clip,
                "epsilon": self.observation_epsilon}


@dataclass(frozen=True)
class SACConfig(OffPolicyConfig):
    """SAC (Haarnoja et al. 2018) as `stable_baselines3.SAC`; all values are SB3 defaults."""

    learning_rate: float = _f(3e-4, "Adam rate of actor, critics and entropy coefficient", **_LR)
    ent_coef: str = _f("auto", "entropy coefficient: auto (learned from 1.0), auto_<init> or "
                               "a fixed positive number")
    target_entropy: str = _f("auto", "target entropy of the learned coefficient: auto "
                                     "(-dim(A) = -3) or a number")
    target_update_interval: int = _f(1, "updates between target updates", low=1, high=_MAX)

    def __post_init__(self) -> None:
        _check_common(self)
        _check_auto_or_float("ent_coef", self.ent_coef, 0.0, positive=True)
        _check_auto_or_float("target_entropy", self.target_entropy, 0.0, positive=False)
        if self.library == "sbx" and self.target_update_interval != 1:
            raise ValueError("target_update_interval must be 1 with library sbx (sbx updates "
                             "the targets after every update)")

    def sb3_kwargs(self, steps: int) -> dict[str, Any]:
        """Keyword arguments of `stable_baselines3.SAC` (or `sbx.SAC`) for a run of `steps`
        env steps."""
        interval = ({"target_update_interval": self.target_update_interval}
                    if self.library == "sb3" else {})
        return {
            **_off_policy_kwargs(self, steps),
            "ent_coef": self.ent_coef,
            "target_entropy": self.target_entropy,
            **interval,
        }


@dataclass(frozen=True)
class DDPGConfig(OffPolicyConfig):
    """DDPG as `stable_baselines3.DDPG` (TD3 with one critic, no policy delay and no target
    smoothing); SB3 defaults plus Gaussian exploration noise."""

    learning_rate: float = _f(1e-3, "Adam rate of actor and critic", **_LR)
    net_arch: tuple[int, ...] = _f((400, 300), "hidden layer sizes (SB3's TD3/DDPG default)")
    n_critics: int = _f(1, "critics", low=1, high=10)
    action_noise_sigma: float = _f(0.1, "std of the Gaussian exploration noise per action "
                                         "dimension (then clipped)", low=0.0, high=10.0)

    def sb3_kwargs(self, steps: int) -> dict[str, Any]:
        """Keyword arguments of `stable_baselines3.DDPG` (or `sbx.DDPG`) for a run of
        `steps` env steps."""
        from stable_baselines3.common.noise import NormalActionNoise

        return {
            **_off_policy_kwargs(self, steps),
            "action_noise": NormalActionNoise(
                mean=np.zeros(ACT_DIM), sigma=np.full(ACT_DIM, self.action_noise_sigma)
            ),
        }


Hyperparameters = SACConfig | DDPGConfig


def _off_policy_kwargs(config: Hyperparameters, steps: int) -> dict[str, Any]:
    """The keyword arguments SAC and DDPG share (in SB3 and in sbx; sbx runs on the CPU
    JAX finds and takes no `device`)."""
    device = {"device": "cpu"} if config.library == "sb3" else {}
    return {
        **device,
        "learning_rate": config.learning_rate,
        "buffer_size": _replay_size(config.buffer_size, steps),
        "learning_starts": config.learning_starts,
        "batch_size": config.batch_size,
        "tau": config.tau,
        "gamma": config.gamma,
        "train_freq": config.train_freq,
        "gradient_steps": config.gradient_steps,
        "replay_buffer_kwargs": {"handle_timeout_termination": config.handle_timeout_termination},
        "policy_kwargs": {
            "net_arch": list(config.net_arch),
            "activation_fn": _activation(config.activation, config.library),
            "n_critics": config.n_critics,
        },
    }


HYPERPARAMETERS: dict[str, type[SACConfig] | type[DDPGConfig]] = {
    "sac": SACConfig, "ddpg": DDPGConfig}


def default_hyperparameters(method: str) -> Hyperparameters:
    """The frozen defaults of `method` ("sac" or "ddpg")."""
    if method not in HYPERPARAMETERS:
        raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")
    return HYPERPARAMETERS[method]()


@dataclass(frozen=True)
class RunSettings:
    """Budget, evaluation schedule and task of one training run (not hyper-parameters)."""

    steps: int = _f(100_000, "env steps per run (the paper's budget)", low=1, high=_MAX)
    eval_every: int = _f(10_000, "env steps between evaluations (plus step 0 and the last)",
                         low=1, high=_MAX)
    eval_episodes: int = _f(10, "deterministic episodes per evaluation, held-out seeds",
                            low=1, high=BLOCK)
    max_episode_steps: int = _f(500, "episode time limit (500 in the paper)", low=1,
                                high=100_000)
    trajectory: Literal["square", "spline", "authors_square"] = _f(
        "square", "target trajectory", choices=TASK_OPTIONS["trajectory"])
    start: Literal["random", "first"] = _f("random", "first sample of the spline",
                                           choices=TASK_OPTIONS["start"])
    reward: Literal["paper", "surrol"] = _f("paper", "reward formula",
                                            choices=TASK_OPTIONS["reward"])
    termination: Literal["centre", "surrol"] = _f("centre", "out-of-view rule",
                                                  choices=TASK_OPTIONS["termination"])
    expert: Literal["ibvs", "surrol"] = _f("ibvs", "scripted expert (reference policy)",
                                           choices=TASK_OPTIONS["expert"])
    observation: Literal["replica", "surrol"] = _f("replica", "observation layout",
                                                   choices=TASK_OPTIONS["observation"])
    roll: Literal["level", "surrol"] = _f("level", "automatic roll correction",
                                          choices=TASK_OPTIONS["roll"])
    torch_threads: int = _f(1, "torch threads per process", low=1, high=256)
    final_episodes: int = _f(0, "episodes of one more evaluation of the finished policy, on "
                                "episodes no periodic evaluation uses (0: none)", low=0,
                             high=BLOCK - FINAL_OFFSET, omit_at_default=True)

    def __post_init__(self) -> None:
        check_fields(self)
        check_evaluation_count(self.steps, self.eval_every)
        check_final_episodes(self.eval_episodes, self.final_episodes)

    def task(self) -> TaskConfig:
        options = {name: getattr(self, name) for name in TASK_OPTIONS}
        return TaskConfig(max_steps=self.max_episode_steps, **options)

    def eval_steps(self) -> tuple[int, ...]:
        """Step 0, every `eval_every` steps, and the last step."""
        steps = list(range(0, self.steps + 1, self.eval_every))
        if steps[-1] != self.steps:
            steps.append(self.steps)
        return tuple(steps)


def to_dict(config: Hyperparameters | RunSettings) -> dict[str, Any]:
    """A JSON-ready dict of a config (tuples become lists; fields added since runs were
    committed are left out at their defaults, so those runs' settings still match)."""
    return settings_fields(config)


def sb3_machine_info(library: str = "sb3") -> dict[str, object]:
    """The machine and the library versions an SB3 (or sbx) run used."""
    import os

    import torch

    from infra.machine import machine_info

    packages = ("torch", "stable-baselines3", "gymnasium", "numpy")
    if library == "sbx":
        return machine_info((*packages, "sbx-rl", "jax", "jaxlib", "flax"), device="cpu",
                            torch_threads=torch.get_num_threads(),
                            xla_flags=os.environ.get("XLA_FLAGS", ""))
    return machine_info(packages, device="cpu", torch_threads=torch.get_num_threads())
