"""All IQL hyper-parameters and run settings in one frozen dataclass (CORL style)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

VARIANTS = ("iql", "bc", "true-reward")


@dataclass(frozen=True)
class IQLConfig:
    """Hyper-parameters of one IQL run; defaults follow the official IQL MuJoCo config."""

    # networks
    hidden_dims: tuple[int, ...] = (256, 256)
    init_gain: float = math.sqrt(2.0)  # orthogonal init gain for every kernel (official)
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    # optimisation
    actor_lr: float = 3e-4  # cosine-decayed to 0 over `steps`
    value_lr: float = 3e-4
    critic_lr: float = 3e-4
    batch_size: int = 256
    discount: float = 0.99
    tau: float = 0.005  # Polyak rate of the target twin Q
    # IQL
    expectile: float = 0.7
    temperature: float = 3.0  # AWR inverse temperature beta
    max_weight: float = 100.0  # clip of exp(beta * advantage)
    reward_scale: float = 1000.0  # rewards *= reward_scale / (max - min trajectory return)
    variant: str = "iql"  # "iql" (OTR rewards), "bc" (unit weights), "true-reward"
    # run
    steps: int = 1_000_000  # total gradient steps; also the cosine schedule horizon
    eval_every: int = 10_000
    eval_episodes: int = 10
    keep_paths: int = 3  # episodes per seed whose cube/aim paths are kept
    keep_paths_at: tuple[int, ...] | None = None  # None: first, middle and last evaluation
    updates_per_call: int = 1_000  # gradient steps fused into one compiled lax.scan
    fast_compile: bool = False  # low XLA optimisation: ~4x faster compiles (tests, tiny runs)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        for name in ("steps", "eval_every", "eval_episodes", "batch_size", "updates_per_call"):
            if int(getattr(self, name)) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.keep_paths < 0:
            raise ValueError(f"keep_paths must be >= 0, got {self.keep_paths}")
        if not 0.0 < self.expectile < 1.0:
            raise ValueError(f"expectile must be in (0, 1), got {self.expectile}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau}")
        if not self.hidden_dims or min(self.hidden_dims) <= 0:
            raise ValueError(f"hidden_dims must be positive, got {self.hidden_dims}")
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
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> IQLConfig:
        d = dict(d)
        d["hidden_dims"] = tuple(d["hidden_dims"])
        if d.get("keep_paths_at") is not None:
            d["keep_paths_at"] = tuple(d["keep_paths_at"])
        return cls(**d)
