"""Statistics over training seeds with honest coverage at small n.

* the mean: a t-based 95 % CI (Student's t with n - 1 degrees of freedom);
* the IQM (rliable's interquartile mean): a BCa bootstrap 95 % CI;
* a difference of two groups' means: a paired t CI when both groups share their seeds (and so
  their evaluation episodes), otherwise Welch's t CI.

With fewer than two values per group no interval exists: the bounds are NaN and every claim
that needs one is inconclusive. Every interval is over training seeds; all groups of a profile
train on one dataset seed, so no interval carries dataset variance.

rliable's stratified bootstrap pays off across several tasks; with one task it reduces to the
plain bootstrap, whose percentile interval under-covers at five seeds, so the t intervals
above are used for means and differences.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

import numpy as np
from scipy import optimize, stats

BOOTSTRAP_RESAMPLES = 20_000
# The fewest values for which a BCa interval of the IQM is given: below it the interval
# under-covers (simulated coverage of a nominal 95 % interval on Beta(8, 2) values, 300
# samples each: 0.75 at n = 3, 0.89 at n = 5, 0.94 at n = 10; tests/pipeline/test_stats.py
# checks the two ends), so summaries give none and tables say so.
MIN_BOOTSTRAP_N = 10
CONFIDENCE = 0.95  # of every interval; `at_confidence` changes it for a block


@contextmanager
def at_confidence(level: float) -> Iterator[None]:
    """Every interval of this module at `level` inside the block (for multiplicity
    corrections, which re-judge a claim at a stricter level)."""
    global CONFIDENCE
    if not 0 < level < 1:
        raise ValueError(f"confidence must be in (0, 1), got {level}")
    before, CONFIDENCE = CONFIDENCE, level
    try:
        yield
    finally:
        CONFIDENCE = before
NAN = float("nan")


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: the 25 %-trimmed mean (rliable's IQM)."""
    return stats.trim_mean(values, 0.25, axis=axis)


def t_interval(values: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """t-based 95 % CI of the mean; (NaN, NaN) below two values."""
    x = np.asarray(values, dtype=np.float64)
    if x.size < 2:
        return NAN, NAN
    half = float(stats.t.ppf(0.5 + CONFIDENCE / 2, x.size - 1)) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean() - half), float(x.mean() + half)


def bootstrap_ci(
    values: np.ndarray,
    statistic: Callable[..., np.ndarray],
    seed: int = 0,
    resamples: int = BOOTSTRAP_RESAMPLES,
) -> tuple[float, float]:
    """BCa bootstrap 95 % CI of `statistic` over a 1-D array; a constant array gives its value
    twice, fewer than two values give (NaN, NaN)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size < 2:
        return NAN, NAN
    if np.all(values == values[0]):
        point = float(statistic(values, axis=-1))
        return point, point
    result = stats.bootstrap(
        (values,), statistic, n_resamples=resamples, confidence_level=CONFIDENCE,
        method="BCa", vectorized=True, random_state=np.random.default_rng(seed),
    )
    low, high = result.confidence_interval.low, result.confidence_interval.high
    if not (np.isfinite(low) and np.isfinite(high)):  # BCa degenerates on near-ties
        result = stats.bootstrap(
            (values,), statistic, n_resamples=resamples, confidence_level=CONFIDENCE,
            method="percentile", vectorized=True, random_state=np.random.default_rng(seed),
        )
        low, high = result.confidence_interval.low, result.confidence_interval.high
    return float(low), float(high)


def summarise(values: np.ndarray, seed: int = 0) -> dict[str, float | None]:
    """Mean with its t CI, std (ddof 1), IQM with its BCa CI, over seeds; a bound that does
    not exist (fewer than two seeds, or fewer than MIN_BOOTSTRAP_N for the IQM's) is None,
    so the summary stays valid JSON."""
    values = np.asarray(values, dtype=np.float64)
    mean_ci = [None if math.isnan(v) else v for v in t_interval(values)]
    iqm_ci: list[float | None] = [None, None]
    if values.size >= MIN_BOOTSTRAP_N:
        iqm_ci = [None if math.isnan(v) else v for v in bootstrap_ci(values, iqm, seed)]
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


def difference_ci(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    seeds_a: Sequence[int] | None = None,
    seeds_b: Sequence[int] | None = None,
) -> tuple[float, float, float, str]:
    """mean(a) - mean(b), its 95 % CI and the method: "paired t" when both groups ran the same
    seeds (given in the same order), else "Welch t". Bounds are NaN when a group has fewer
    than two values."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    point = float(x.mean() - y.mean())
    paired = seeds_a is not None and seeds_b is not None and list(seeds_a) == list(seeds_b)
    if paired:
        low, high = t_interval(x - y)
        return point, low, high, "paired t"
    if x.size < 2 or y.size < 2:
        return point, NAN, NAN, "Welch t"
    va, vb = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    se = math.sqrt(va + vb)
    if se == 0.0:
        return point, point, point, "Welch t"
    df = (va + vb) ** 2 / (va**2 / (x.size - 1) + vb**2 / (y.size - 1))
    half = float(stats.t.ppf(0.5 + CONFIDENCE / 2, df)) * se
    return point, point - half, point + half, "Welch t"


def binomial_interval(successes: int, trials: int) -> tuple[float, float]:
    """Clopper-Pearson (exact) 95 % CI of a proportion; (NaN, NaN) without trials."""
    if trials < 1:
        return NAN, NAN
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(CONFIDENCE, "exact")
    return float(ci.low), float(ci.high)


def normalised_score(value: float, zero: float, expert: float) -> float:
    """D4RL-style score: 0 = the zero-action policy, 100 = the expert, same task and reward."""
    if expert == zero:
        return NAN
    return 100.0 * (value - zero) / (expert - zero)


def mann_whitney_p(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """Two-sided p of Mann-Whitney's U test, exact (scipy's permutation distribution; ties
    handled by permutation too); NaN below two values a group."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size < 2 or y.size < 2:
        return NAN
    method = "exact" if not np.intersect1d(x, y).size and len(set(x)) == x.size and len(
        set(y)) == y.size else stats.PermutationMethod(n_resamples=np.inf)
    return float(stats.mannwhitneyu(x, y, alternative="two-sided", method=method).pvalue)


def wilcoxon_p(d: Sequence[float] | np.ndarray) -> float:
    """Two-sided p of Wilcoxon's signed-rank test of paired differences `d`, exact (zero
    differences dropped, as Wilcoxon's own procedure does); NaN with fewer than two non-zero
    differences."""
    x = np.asarray(d, dtype=np.float64)
    x = x[x != 0]
    if x.size < 2:
        return NAN
    method = "exact" if len(set(np.abs(x))) == x.size else stats.PermutationMethod(
        n_resamples=np.inf)
    return float(stats.wilcoxon(x, alternative="two-sided", method=method).pvalue)


def welch_power(delta: float, sd_a: float, n_a: int, sd_b: float, n_b: int) -> float:
    """Power of the two-sided Welch t test at level 1 - CONFIDENCE to find a true difference
    `delta` between groups of standard deviations sd_a, sd_b and sizes n_a, n_b (noncentral t
    at the Welch-Satterthwaite degrees of freedom)."""
    va, vb = sd_a**2 / n_a, sd_b**2 / n_b
    se = math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    crit = float(stats.t.ppf(0.5 + CONFIDENCE / 2, df))
    nc = abs(delta) / se
    power = float(stats.nct.sf(crit, df, nc) + stats.nct.cdf(-crit, df, nc))
    if not math.isfinite(power):  # scipy's noncentral t fails far in its tail
        power = 1.0 if nc > crit else 0.0
    return power


def detectable_difference(sd_a: float, n_a: int, sd_b: float, n_b: int,
                          power: float = 0.8) -> float:
    """The smallest true difference the two-sided Welch t test finds with probability
    `power` at these standard deviations and sizes (root of welch_power)."""
    if sd_a <= 0 and sd_b <= 0:
        return 0.0
    se = math.sqrt(sd_a**2 / n_a + sd_b**2 / n_b)
    return float(optimize.brentq(lambda d: welch_power(d, sd_a, n_a, sd_b, n_b) - power,
                                 1e-9 * se, 50 * se))
