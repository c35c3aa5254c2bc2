"""Every SAC / DDPG hyper-parameter and run setting, one frozen dataclass each.

Defaults are stable-baselines3 2.9's own defaults, except DDPG's exploration noise (SB3 adds
none unless asked; we use Gaussian noise with sigma 0.1, as SB3's docs and RL Zoo do). The
replay buffer is capped at the run's step budget, which changes nothing but its size.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from env.seeds import BLOCK
from env.task import ACT_DIM, TaskConfig

METHODS = ("sac", "ddpg")
ACTIVATIONS = ("relu", "tanh")


def _activation(name: str) -> type:
    from torch import nn

    return {"relu": nn.ReLU, "tanh": nn.Tanh}[name]


def _replay_size(buffer_size: int, steps: int) -> int:
    # A buffer of at least `steps` transitions never wraps during the run, so it stores and
    # samples exactly what SB3's 1e6 default would; for 100k steps, memory and checkpoints
    # are 10x smaller.
    return min(buffer_size, steps)


def _check_common(config: SACConfig | DDPGConfig) -> None:
    if config.activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {ACTIVATIONS}, got {config.activation!r}")
    if not config.net_arch or min(config.net_arch) <= 0:
        raise ValueError(f"net_arch must be positive layer sizes, got {config.net_arch}")
    for name in ("buffer_size", "batch_size", "train_freq", "gradient_steps", "n_critics"):
        if int(getattr(config, name)) <= 0:
            raise ValueError(f"{name} must be > 0, got {getattr(config, name)}")


@dataclass(frozen=True)
class SACConfig:
    """SAC (Haarnoja et al. 2018) as `stable_baselines3.SAC`; all values are SB3 defaults."""

    learning_rate: float = 3e-4  # Adam, shared by actor, both critics and the entropy coef
    buffer_size: int = 1_000_000  # capped at the run's step budget (see _replay_size)
    learning_starts: int = 100  # uniform random actions (and no updates) before this step
    batch_size: int = 256
    tau: float = 0.005  # Polyak rate of the target critics
    gamma: float = 0.99
    train_freq: int = 1  # env steps between updates
    gradient_steps: int = 1  # updates per train_freq
    ent_coef: str = "auto"  # learned temperature alpha, initialised at 1.0
    target_entropy: str = "auto"  # -dim(A) = -3
    target_update_interval: int = 1
    net_arch: tuple[int, ...] = (256, 256)  # actor and each critic
    activation: str = "relu"
    n_critics: int = 2  # clipped double Q
    handle_timeout_termination: bool = True  # bootstrap through 500-step truncations

    def __post_init__(self) -> None:
        _check_common(self)

    def sb3_kwargs(self, steps: int) -> dict[str, Any]:
        """Keyword arguments of `stable_baselines3.SAC` for a run of `steps` env steps."""
        return {
            **_off_policy_kwargs(self, steps),
            "ent_coef": self.ent_coef,
            "target_entropy": self.target_entropy,
            "target_update_interval": self.target_update_interval,
        }


@dataclass(frozen=True)
class DDPGConfig:
    """DDPG as `stable_baselines3.DDPG` (TD3 with one critic, no policy delay and no target
    smoothing); SB3 defaults plus Gaussian exploration noise."""

    learning_rate: float = 1e-3  # Adam, actor and critic
    buffer_size: int = 1_000_000  # capped at the run's step budget (see _replay_size)
    learning_starts: int = 100  # uniform random actions (and no updates) before this step
    batch_size: int = 256
    tau: float = 0.005  # Polyak rate of the target actor and critic
    gamma: float = 0.99
    train_freq: int = 1
    gradient_steps: int = 1
    action_noise_sigma: float = 0.1  # NormalActionNoise(0, sigma) per action dim, then clipped
    net_arch: tuple[int, ...] = (400, 300)  # SB3's TD3/DDPG default (Fujimoto et al.)
    activation: str = "relu"
    n_critics: int = 1
    handle_timeout_termination: bool = True

    def __post_init__(self) -> None:
        _check_common(self)

    def sb3_kwargs(self, steps: int) -> dict[str, Any]:
        """Keyword arguments of `stable_baselines3.DDPG` for a run of `steps` env steps."""
        from stable_baselines3.common.noise import NormalActionNoise

        return {
            **_off_policy_kwargs(self, steps),
            "action_noise": NormalActionNoise(
                mean=np.zeros(ACT_DIM), sigma=np.full(ACT_DIM, self.action_noise_sigma)
            ),
        }


Hyperparameters = SACConfig | DDPGConfig


def _off_policy_kwargs(config: Hyperparameters, steps: int) -> dict[str, Any]:
    """The keyword arguments SB3's SAC and DDPG share."""
    return {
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
            "activation_fn": _activation(config.activation),
            "n_critics": config.n_critics,
        },
    }


def default_hyperparameters(method: str) -> Hyperparameters:
    """The frozen defaults of `method` ("sac" or "ddpg")."""
    if method == "sac":
        return SACConfig()
    if method == "ddpg":
        return DDPGConfig()
    raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")


@dataclass(frozen=True)
class RunConfig:
    """Budget, evaluation schedule and task of one training run."""

    steps: int = 100_000  # env steps (the paper's budget for SAC and DDPG)
    eval_every: int = 10_000  # env steps between evaluations (plus step 0 and the last step)
    eval_episodes: int = 10  # deterministic episodes per evaluation, held-out seeds
    max_episode_steps: int = 500
    trajectory: Literal["square", "spline"] = "square"
    torch_threads: int = 1  # per process

    def __post_init__(self) -> None:
        for name in ("steps", "eval_every", "eval_episodes", "max_episode_steps", "torch_threads"):
            if int(getattr(self, name)) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.eval_episodes > BLOCK:
            raise ValueError(f"eval_episodes must be <= {BLOCK}, got {self.eval_episodes}")
        if self.trajectory not in ("square", "spline"):
            raise ValueError(f"unknown trajectory {self.trajectory!r}")

    def task(self) -> TaskConfig:
        return TaskConfig(trajectory=self.trajectory, max_steps=self.max_episode_steps)

    def eval_steps(self) -> tuple[int, ...]:
        """Step 0, every `eval_every` steps, and the last step."""
        steps = list(range(0, self.steps + 1, self.eval_every))
        if steps[-1] != self.steps:
            steps.append(self.steps)
        return tuple(steps)


def to_dict(config: Hyperparameters | RunConfig) -> dict[str, Any]:
    """A JSON-ready dict of a config (tuples become lists)."""
    return {
        k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(config).items()
    }


def sb3_machine_info() -> dict[str, object]:
    """The machine and the library versions an SB3 run used."""
    import torch

    from infra.machine import machine_info

    return machine_info(("torch", "stable-baselines3", "gymnasium", "numpy"), device="cpu",
                        torch_threads=torch.get_num_threads())
