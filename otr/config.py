"""Default settings of OTR reward labelling, in one frozen dataclass."""

from __future__ import annotations

import dataclasses
import numbers
from typing import Any, Literal

import numpy as np

from infra.cli import check_fields

CostName = Literal["cosine", "sqeuclidean"]
DType = Literal["float32", "float64"]

# Bounds of the L1 column-marginal error of a Sinkhorn solve (the mass, out of 1, that the
# coupling puts in the wrong columns). Measured with the default settings on `env collect`
# data (seed 0): at most 1.9e-6 for 100 trajectories x 10 experts and 8.9e-8 for 6 x 3;
# 50 iterations give up to 2.8e-4 (rewards change by < 3e-4), 20 iterations up to 9.5e-3
# (rewards change by up to 0.03 of alpha = 5), 10 iterations or epsilon = 1e-3 about 0.1
# (rewards change by up to 0.6, 4-6 % of the winning experts change).
MARGINAL_ERROR_WARN = 1e-4  # above: the labels are written with a warning
MARGINAL_ERROR_FAIL = 1e-2  # above: nothing is written, exit status 1
MAX_ITERATIONS = 1_000_000
MAX_CHUNK = 65_536
MAX_WORKERS = 256
MAX_PAD_MULTIPLE = 65_536


def field(default: Any, *, low: float | None = None, high: float | None = None,
          open_low: bool = False) -> Any:
    """A dataclass field with the bounds that `infra.cli.check_fields` and the CLI read."""
    kind = type(default) if default is not None else float if isinstance(low, float) else int
    return dataclasses.field(default=default, metadata={
        "low": low, "high": high, "open_low": open_low, "kind": kind})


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
      tolerance: if set, stop a problem once the L1 column-marginal error is below it
        (at most MARGINAL_ERROR_FAIL).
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

    alpha: float = field(5.0, low=0.0, high=1e6, open_low=True)
    beta: float = field(1.0, low=0.0, high=1e6)
    normalize_beta_by_dim: bool = False
    epsilon: float = field(0.01, low=0.0, high=1e6, open_low=True)
    iterations: int = field(100, low=1, high=MAX_ITERATIONS)
    tolerance: float | None = field(None, low=0.0, high=MARGINAL_ERROR_FAIL, open_low=True)
    check_every: int = field(10, low=1, high=MAX_ITERATIONS)
    cost: CostName = "cosine"
    cosine_ridge: float = field(1e-8, low=0.0, high=1.0)
    standardize: bool = False
    use_actions: bool = False
    absorb_threshold: float = field(25.0, low=0.0, high=40.0, open_low=True)
    chunk_size: int | None = field(None, low=1, high=MAX_CHUNK)
    workers: int | None = field(None, low=1, high=MAX_WORKERS)
    pad_multiple: int = field(1, low=1, high=MAX_PAD_MULTIPLE)
    dtype: DType = "float32"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and f.default is None:
                continue
            kind = f.metadata.get("kind", type(f.default))
            if kind is bool and not isinstance(value, bool):
                raise ValueError(f"{f.name} must be True or False, got {value!r}")
            if kind in (int, float) and isinstance(value, bool | np.bool_):
                raise ValueError(f"{f.name} must be a number, got {value!r}")
            if kind is int:
                if not isinstance(value, numbers.Integral):
                    raise ValueError(f"{f.name} must be an integer, got {value!r}")
                object.__setattr__(self, f.name, int(value))
            if kind is float:
                if not isinstance(value, numbers.Real):
                    raise ValueError(f"{f.name} must be a number, got {value!r}")
                object.__setattr__(self, f.name, float(value))
        check_fields(self)
        if self.cost not in ("cosine", "sqeuclidean"):
            raise ValueError(f"unknown cost {self.cost!r}")
        if self.dtype not in ("float32", "float64"):
            raise ValueError(f"unknown dtype {self.dtype!r}")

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
