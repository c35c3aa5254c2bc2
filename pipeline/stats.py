"""Summary statistics over seeds: mean, std, IQM and percentile-bootstrap 95 % CIs."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import stats

BOOTSTRAP_RESAMPLES = 20_000
CONFIDENCE = 0.95


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: the 25 %-trimmed mean (rliable's IQM)."""
    return stats.trim_mean(values, 0.25, axis=axis)


def bootstrap_ci(
    values: np.ndarray,
    statistic: Callable[..., np.ndarray],
    seed: int = 0,
    resamples: int = BOOTSTRAP_RESAMPLES,
) -> tuple[float, float]:
    """Percentile-bootstrap 95 % CI of `statistic` over the entries of a 1-D array."""
    values = np.asarray(values, dtype=np.float64)
    if values.size < 2 or np.all(values == values[0]):
        point = float(statistic(values, axis=-1))
        return point, point
    result = stats.bootstrap(
        (values,),
        statistic,
        n_resamples=resamples,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,
        random_state=np.random.default_rng(seed),
    )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def summarise(values: np.ndarray, seed: int = 0) -> dict[str, float]:
    """Mean, std (ddof 1), IQM and their bootstrap 95 % CIs over seeds."""
    values = np.asarray(values, dtype=np.float64)
    mean_ci = bootstrap_ci(values, np.mean, seed)
    iqm_ci = bootstrap_ci(values, iqm, seed)
    return {
        "n": int(values.size),
        "mean": float(values.mean()),
        "std": float(values.std(ddof=1)) if values.size > 1 else 0.0,
        "mean_ci_low": mean_ci[0],
        "mean_ci_high": mean_ci[1],
        "iqm": float(iqm(values)),
        "iqm_ci_low": iqm_ci[0],
        "iqm_ci_high": iqm_ci[1],
    }


def difference_ci(a: np.ndarray, b: np.ndarray, seed: int = 0) -> tuple[float, float, float]:
    """Mean(a) - mean(b) with a bootstrap 95 % CI, resampling the two groups independently."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    point = float(a.mean() - b.mean())
    if a.size < 2 or b.size < 2:
        return point, point, point
    result = stats.bootstrap(
        (a, b),
        lambda x, y, axis: np.mean(x, axis=axis) - np.mean(y, axis=axis),
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,
        paired=False,
        random_state=np.random.default_rng(seed),
    )
    return point, float(result.confidence_interval.low), float(result.confidence_interval.high)
