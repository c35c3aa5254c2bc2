"""Hyper-parameters (one frozen dataclass per learner, CleanRL style) and run settings of the
offline learners, apart. Every field's metadata holds its help text and bounds; the command
line is derived from them (infra.cli.add_dataclass_options) and every value is range-checked
when a dataclass is built (NaN and infinity are always refused)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from infra.cli import check_fields, settings_fields
from infra.cli import option_field as _f  # a field with its help and bounds
from infra.run import check_evaluation_count, check_final_episodes

MAX_STEPS = 10**9  # the learners count steps in int32



def _parse_steps_list(text: str) -> tuple[int, ...]:
    import argparse

    try:
        return tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"bad step list {text!r} (use e.g. 10000,500000,1000000)") from None


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning: the Gaussian actor of IQL fitted with unit weights."""

    hidden_dims: tuple[int, ...] = _f((256, 256), "hidden layer sizes of every network",
                                      aliases=("--hidden",))
    init_gain: float = _f(math.sqrt(2.0), "orthogonal init gain of every kernel",
                          low=0.0, high=100.0, open_low=True)
    log_std_min: float = _f(-5.0, "lower clip of the actor's log-std", low=-20.0, high=2.0)
    log_std_max: float = _f(2.0, "upper clip of the actor's log-std", low=-20.0, high=5.0)
    actor_lr: float = _f(3e-4, "actor Adam rate, cosine-decayed to 0 over the run's steps",
                         low=0.0, high=1.0, open_low=True)
    batch_size: int = _f(256, "transitions per gradient step", low=1, high=1 << 16)

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.hidden_dims or min(self.hidden_dims) <= 0 or max(self.hidden_dims) > 8192:
            raise ValueError(f"hidden_dims must be in [1, 8192], got {self.hidden_dims}")
        if self.log_std_min >= self.log_std_max:
            raise ValueError(f"log_std_min {self.log_std_min} must be below log_std_max "
                             f"{self.log_std_max}")

    def to_dict(self) -> dict:
        return settings_fields(self)

    @classmethod
    def from_dict(cls, d: dict) -> Any:
        d = {k: v for k, v in d.items() if k in {f.name for f in dataclasses.fields(cls)}}
        d["hidden_dims"] = tuple(d["hidden_dims"])
        return cls(**d)


@dataclass(frozen=True)
class IQLConfig(BCConfig):
    """IQL (Kostrikov et al. 2022); defaults follow the official MuJoCo config."""

    value_lr: float = _f(3e-4, "value Adam rate", low=0.0, high=1.0, open_low=True)
    critic_lr: float = _f(3e-4, "twin-Q Adam rate", low=0.0, high=1.0, open_low=True)
    discount: float = _f(0.99, "discount factor", low=0.0, high=1.0)
    tau: float = _f(0.005, "Polyak rate of the target twin Q", low=0.0, high=1.0, open_low=True)
    expectile: float = _f(0.7, "expectile of the value regression, in (0, 1)",
                          low=0.0, high=1.0, open_low=True)
    temperature: float = _f(3.0, "AWR inverse temperature beta", low=0.0, high=1000.0)
    max_weight: float = _f(100.0, "clip of exp(beta * advantage)",
                           low=0.0, high=1e6, open_low=True)
    reward_scale: float = _f(1000.0, "rewards *= scale / (max - min trajectory return)",
                             low=0.0, high=1e9, open_low=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.expectile < 1.0:
            raise ValueError(f"expectile must be in (0, 1), got {self.expectile}")


@dataclass(frozen=True)
class TD3BCConfig:
    """TD3+BC (Fujimoto & Gu 2021); defaults follow the paper's. Its Adam rates are constant
    (no cosine decay), its kernels orthogonal like IQL's (the reference uses PyTorch's
    default initialisation), and its rewards are used as they are (no reward scale)."""

    hidden_dims: tuple[int, ...] = _f((256, 256), "hidden layer sizes of every network",
                                      aliases=("--hidden",))
    init_gain: float = _f(math.sqrt(2.0), "orthogonal init gain of every kernel",
                          low=0.0, high=100.0, open_low=True)
    actor_lr: float = _f(3e-4, "actor Adam rate", low=0.0, high=1.0, open_low=True)
    critic_lr: float = _f(3e-4, "twin-Q Adam rate", low=0.0, high=1.0, open_low=True)
    batch_size: int = _f(256, "transitions per gradient step", low=1, high=1 << 16)
    discount: float = _f(0.99, "discount factor", low=0.0, high=1.0)
    tau: float = _f(0.005, "Polyak rate of the target networks", low=0.0, high=1.0,
                    open_low=True)
    policy_noise: float = _f(0.2, "std of the target policy's smoothing noise", low=0.0,
                             high=10.0)
    noise_clip: float = _f(0.5, "clip of the smoothing noise", low=0.0, high=10.0)
    policy_freq: int = _f(2, "critic steps per actor (and target) step", low=1, high=1000)
    alpha: float = _f(2.5, "weight of the Q term against the BC term (lambda = alpha / "
                           "mean |Q|)", low=0.0, high=1e6)
    normalize_states: bool = _f(True, "standardise observations by the data set's mean and "
                                      "std")

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.hidden_dims or min(self.hidden_dims) <= 0 or max(self.hidden_dims) > 8192:
            raise ValueError(f"hidden_dims must be in [1, 8192], got {self.hidden_dims}")

    to_dict = BCConfig.to_dict
    from_dict = classmethod(BCConfig.from_dict.__func__)  # type: ignore[attr-defined]


@dataclass(frozen=True)
class RunSettings:
    """Budget, evaluation schedule and compilation of one run (not part of the algorithm)."""

    steps: int = _f(1_000_000, "gradient steps per seed (also the actor's cosine horizon)",
                    low=1, high=MAX_STEPS, required=True)
    eval_every: int = _f(10_000, "gradient steps between evaluations", low=1, high=MAX_STEPS,
                         required=True)
    eval_episodes: int = _f(10, "evaluation episodes per seed", low=1, high=1000)
    keep_paths: int = _f(3, "episodes per seed whose cube/aim paths are kept", low=0, high=1000)
    keep_paths_at: tuple[int, ...] | None = _f(
        None, "evaluation steps whose paths and policies are kept (default: first, middle and "
              "last evaluation)", parse=_parse_steps_list)
    updates_per_call: int = _f(1_000, "gradient steps fused into one compiled call",
                               low=1, high=MAX_STEPS)
    fast_compile: bool = _f(False, "low XLA optimisation: quicker start, slower steps")
    final_episodes: int = _f(0, "episodes of one more evaluation of the finished policy, on "
                                "episodes no periodic evaluation uses (0: none)", low=0,
                             high=500, omit_at_default=True)

    def __post_init__(self) -> None:
        check_fields(self)
        check_evaluation_count(self.steps, self.eval_every)
        check_final_episodes(self.eval_episodes, self.final_episodes)
        if self.keep_paths_at is not None:
            bad = [s for s in self.keep_paths_at if s not in self.eval_steps()]
            if bad:
                raise ValueError(f"keep_paths_at {bad} are not evaluation steps")

    def eval_steps(self) -> tuple[int, ...]:
        """Evaluation steps: 0 (the initial policy), every `eval_every` steps, the final step."""
        steps = list(range(0, self.steps + 1, self.eval_every))
        if steps[-1] != self.steps:
            steps.append(self.steps)
        return tuple(steps)

    def path_steps(self) -> tuple[int, ...]:
        """Evaluation steps at which per-step cube/aim paths are kept; by default the first
        evaluation after training started, the middle one and the last one."""
        if self.keep_paths_at is not None:
            return tuple(sorted(set(self.keep_paths_at)))
        trained = self.eval_steps()[1:]
        return tuple(sorted({trained[0], trained[(len(trained) - 1) // 2], trained[-1]}))

    def compiler_options(self) -> dict | None:
        """XLA options for jax.jit (None: XLA's defaults)."""
        if not self.fast_compile:
            return None
        return {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}

    def to_dict(self) -> dict:
        return settings_fields(self)

    @classmethod
    def from_dict(cls, d: dict) -> RunSettings:
        d = {k: v for k, v in d.items() if k in {f.name for f in dataclasses.fields(cls)}}
        if d.get("keep_paths_at") is not None:
            d["keep_paths_at"] = tuple(d["keep_paths_at"])
        return cls(**d)
