"""Default settings of OTR reward labelling, in one frozen dataclass."""

from __future__ import annotations

import dataclasses
import numbers
from typing import Literal

import numpy as np

from infra.cli import check_fields
from infra.cli import option_field as _f  # a field with its help and bounds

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



@dataclasses.dataclass(frozen=True)
class OTRConfig:
    """Settings of OTR labelling; each field's help is in its metadata (and `--help`).

    Defaults follow the paper being reproduced (alpha=5, beta=1) and the OTR reference
    code (cosine cost, absolute epsilon 0.01, exactly 100 Sinkhorn iterations, top-1
    expert, raw observations, no actions).
    """

    alpha: float = _f(5.0, "reward scale: r_t = alpha * exp(-beta_eff * c_t)", low=0.0,
                         high=1e6, open_low=True)
    beta: float = _f(1.0, "reward temperature", low=0.0, high=1e6)
    normalize_beta_by_dim: bool = _f(False, "beta_eff = beta / atom dimension (the "
                                               "reference's locomotion variant)")
    epsilon: float = _f(0.01, "absolute entropic regularisation", low=0.0, high=1e6,
                           open_low=True)
    iterations: int = _f(100, "Sinkhorn iterations, g then f (the maximum with "
                                 "--tolerance)", low=1, high=MAX_ITERATIONS)
    tolerance: float | None = _f(None, "stop a problem once its L1 column-marginal error is "
                                          "below this (default: a fixed iteration count)",
                                    low=0.0, high=MARGINAL_ERROR_FAIL, open_low=True)
    check_every: int = _f(10, "iterations between marginal-error checks (--tolerance)",
                             low=1, high=MAX_ITERATIONS)
    cost: CostName = _f("cosine", "1 - cosine similarity (ridge in the denominator, clipped "
                                     "to [0, 2]) or squared Euclidean distance",
                           choices=("cosine", "sqeuclidean"))
    cosine_ridge: float = _f(1e-8, "ridge in the cosine denominator", low=0.0, high=1.0)
    standardize: bool = _f(False, "standardise atoms with the experts' per-dimension "
                                     "mean and std first")
    use_actions: bool = _f(False, "atoms are (s_t, a_t) instead of s_t")
    absorb_threshold: float = _f(25.0, "|log scaling| (nats) above which the stabilised "
                                          "solver rebuilds its kernel", low=0.0, high=40.0,
                                    open_low=True)
    chunk_size: int | None = _f(None, "(trajectory, expert) pairs solved together "
                                         "(default 4 on CPU, 64 on accelerators)",
                                   low=1, high=MAX_CHUNK)
    workers: int | None = _f(None, "chunks solved concurrently (default 2 on CPU, 1 on "
                                      "accelerators)", low=1, high=MAX_WORKERS)
    pad_multiple: int = _f(1, "round padded lengths up to a multiple of this (reuses "
                                 "compiled shapes)", low=1, high=MAX_PAD_MULTIPLE)
    dtype: DType = _f("float32", "floating type of the computation",
                         choices=("float32", "float64"))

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
