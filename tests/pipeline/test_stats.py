"""Interval coverage at the sample sizes the summaries use."""

import numpy as np

from pipeline.analysis.stats import MIN_BOOTSTRAP_N, bootstrap_ci, iqm, summarise


def _coverage(n: int, trials: int = 200) -> float:
    rng = np.random.default_rng(1)
    true = float(iqm(rng.beta(8, 2, 1_000_000)))  # returns bunched below 1, skewed
    hits = 0
    for k in range(trials):
        low, high = bootstrap_ci(rng.beta(8, 2, n), iqm, seed=k, resamples=2000)
        hits += low <= true <= high
    return hits / trials


def test_the_iqm_bootstrap_covers_only_from_its_minimum_sample_size():
    assert _coverage(3) < 0.85  # a nominal 95 % interval that misses a quarter of the time
    assert _coverage(MIN_BOOTSTRAP_N) >= 0.9


def test_summaries_give_no_bootstrap_interval_below_it():
    small = summarise(np.array([0.80, 0.84, 0.78]))
    assert small["iqm_ci_low"] is None and small["iqm_ci_high"] is None
    assert small["mean_ci_low"] is not None  # the t interval of the mean still is
    large = summarise(np.linspace(0.7, 0.9, MIN_BOOTSTRAP_N))
    assert large["iqm_ci_low"] < large["iqm"] < large["iqm_ci_high"]
