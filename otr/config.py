"""Default settings of OTR reward labelling, in one frozen dataclass."""

from __future__ import annotations

import dataclasses
from typing import Literal

CostName = Literal["cosine", "sqeuclidean"]
DType = Literal["float32", "float64"]


@dataclasses.dataclass(frozen=True)
class OTRConfig:
    """Settings of OTR labelling.

    Defaults follow the paper being reproduced (alpha=5, beta=1) and the OTR reference
    code (cosine cost, absolute epsilon 0.01, exactly 100 Sinkhorn iterations, top-1
    expert, raw observations, no actions).

    Attributes:
      alpha: reward scale, r_t = alpha * exp(-beta_eff * c_t).
      beta: reward temperature.
      normalize_beta_by_dim: if True, beta_eff = beta / atom_dim (the reference's
        locomotion/Adroit variant, used there with beta=5); otherwise beta_eff = beta.
      epsilon: absolute entropic regularisation.
      iterations: number of Sinkhorn iterations (the maximum if `tolerance` is set).
      tolerance: if set, stop a problem once the L1 column-marginal error is below it.
      check_every: iterations between two marginal-error checks (tolerance mode).
      cost: "cosine" (1 - <x,y>/(|x||y| + ridge), clipped to [0, 2]) or "sqeuclidean".
      cosine_ridge: ridge in the cosine denominator.
      standardize: standardise atoms with the experts' per-dimension mean/std first.
      use_actions: concatenate actions to observations to form the atoms.
      absorb_threshold: |log scaling| (nats) above which the stabilised solver moves its
        scalings into the log-potentials and rebuilds the kernel.
      chunk_size: (trajectory, expert) pairs solved together; bounds memory. None: 4 on
        CPU (the kernels stay cache-resident), 64 on accelerators.
      workers: chunks solved concurrently (threads). None: 2 on CPU, 1 on accelerators.
      pad_multiple: round padded lengths up to a multiple of this, so that datasets of
        different lengths reuse compiled shapes (1: pad to the longest trajectory only).
      dtype: floating type of the computation.
    """

    alpha: float = 5.0
    beta: float = 1.0
    normalize_beta_by_dim: bool = False
    epsilon: float = 0.01
    iterations: int = 100
    tolerance: float | None = None
    check_every: int = 10
    cost: CostName = "cosine"
    cosine_ridge: float = 1e-8
    standardize: bool = False
    use_actions: bool = False
    absorb_threshold: float = 25.0
    chunk_size: int | None = None
    workers: int | None = None
    pad_multiple: int = 1
    dtype: DType = "float32"

    def __post_init__(self) -> None:
        checks = [
            (self.alpha > 0, f"alpha must be > 0, got {self.alpha}"),
            (self.beta >= 0, f"beta must be >= 0, got {self.beta}"),
            (self.epsilon > 0, f"epsilon must be > 0, got {self.epsilon}"),
            (self.iterations >= 1, f"iterations must be >= 1, got {self.iterations}"),
            (self.check_every >= 1, f"check_every must be >= 1, got {self.check_every}"),
            (self.tolerance is None or self.tolerance > 0,
             f"tolerance must be > 0, got {self.tolerance}"),
            (self.cost in ("cosine", "sqeuclidean"), f"unknown cost {self.cost!r}"),
            (self.chunk_size is None or self.chunk_size >= 1,
             f"chunk_size must be >= 1, got {self.chunk_size}"),
            (self.pad_multiple >= 1, f"pad_multiple must be >= 1, got {self.pad_multiple}"),
            (self.workers is None or self.workers >= 1,
             f"workers must be >= 1, got {self.workers}"),
            (self.dtype in ("float32", "float64"), f"unknown dtype {self.dtype!r}"),
            (0 < self.absorb_threshold <= 40,
             f"absorb_threshold must be in (0, 40], got {self.absorb_threshold}"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(message)

    @classmethod
    def locomotion(cls, **overrides: object) -> OTRConfig:
        """The reference's MuJoCo/Adroit setting: alpha=5, beta=5, beta divided by atom dim."""
        settings: dict[str, object] = {"alpha": 5.0, "beta": 5.0, "normalize_beta_by_dim": True}
        settings.update(overrides)
        return cls(**settings)  # type: ignore[arg-type]

    def effective_beta(self, atom_dim: int) -> float:
        """The multiplier of the per-step cost inside the exponential."""
        return self.beta / atom_dim if self.normalize_beta_by_dim else self.beta

    def to_dict(self) -> dict[str, object]:
        """Plain dict of the settings (for JSON sidecars)."""
        return dataclasses.asdict(self)
