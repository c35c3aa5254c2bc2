"""Property tests over shapes, lengths and values (fixed padded shapes: one compile each)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from otr import OTRConfig, otr_rewards

N_PAD = 8
ALPHA = 5.0
SETTINGS = settings(max_examples=20, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


@st.composite
def padded_problems(draw: st.DrawFn, max_abs: float = 100.0) -> tuple[np.ndarray, ...]:
    """Random trajectories and experts of 1..8 steps in 1 or 3 dims, some states zero."""
    dim = draw(st.sampled_from([1, 3]))
    n_traj, n_exp = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    values = st.floats(-max_abs, max_abs, allow_nan=False, allow_subnormal=False, width=32)

    def side(count: int) -> tuple[np.ndarray, np.ndarray]:
        x = draw(arrays(np.float32, (count, N_PAD, dim), elements=values))
        zero = draw(arrays(np.bool_, (count, N_PAD), elements=st.booleans()))
        x[zero & draw(st.booleans())] = 0.0
        lengths = draw(st.lists(st.integers(1, N_PAD), min_size=count, max_size=count))
        mask = np.arange(N_PAD)[None, :] < np.asarray(lengths)[:, None]
        return x, mask

    x, xm = side(n_traj)
    y, ym = side(n_exp)
    return x, xm, y, ym


def _check(out, xm: np.ndarray, low: float) -> None:
    r = out.rewards
    assert np.all(np.isfinite(r)) and np.all(np.isfinite(out.scores))
    assert np.all(r[~xm] == 0.0)
    valid = r[xm]
    assert np.all(valid >= low) and np.all(valid <= ALPHA)
    assert np.all(out.expert_index == np.argmax(out.scores, axis=1))
    np.testing.assert_allclose(r.sum(1), out.scores.max(1), rtol=1e-5, atol=1e-5)


@SETTINGS
@given(padded_problems())
def test_cosine_rewards_finite_and_in_range(problem: tuple) -> None:
    x, xm, y, ym = problem
    out = otr_rewards(x, xm, y, ym, OTRConfig())
    _check(out, xm, low=ALPHA * np.exp(-2.0) * (1 - 1e-6))  # c_t <= 2, so r > 0
    # values in padded slots do not matter
    x2, y2 = x.copy(), y.copy()
    x2[~xm], y2[~ym] = 7.0, -3.0
    out2 = otr_rewards(x2, xm, y2, ym, OTRConfig())
    np.testing.assert_array_equal(out2.rewards, out.rewards)


@SETTINGS
@given(padded_problems())
def test_float32_epsilon_1e3_stays_finite(problem: tuple) -> None:
    x, xm, y, ym = problem
    out = otr_rewards(x, xm, y, ym, OTRConfig(epsilon=1e-3))
    _check(out, xm, low=ALPHA * np.exp(-2.0) * (1 - 1e-6))


@SETTINGS
@given(padded_problems(max_abs=10.0))
def test_sqeuclidean_rewards_finite_and_in_range(problem: tuple) -> None:
    x, xm, y, ym = problem
    out = otr_rewards(x, xm, y, ym, OTRConfig(cost="sqeuclidean"))
    _check(out, xm, low=0.0)  # large distances may round the reward to 0
