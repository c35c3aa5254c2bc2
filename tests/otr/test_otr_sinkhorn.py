"""The Sinkhorn solvers against POT and ott-jax, marginals, padding and float32 range."""

from __future__ import annotations

import functools
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import ot
import pytest
from otr_synth import smooth_trajectory

from otr import costs
from otr.problem import make_problem
from otr.sinkhorn import Sinkhorn, coupling, log_domain

pytestmark = pytest.mark.filterwarnings("ignore:JAXopt is no longer maintained")

EPS = 0.01
ITERS = 100
ALPHA, BETA = 5.0, 1.0


def _pair(rng: np.random.Generator, n: int, m: int, d: int, smooth: bool) -> tuple:
    if smooth:
        return smooth_trajectory(rng, n, d), smooth_trajectory(rng, m, d)
    return rng.normal(size=(n, d)).astype(np.float32), rng.normal(size=(m, d)).astype(np.float32)


PAD = 64  # problems are padded to PAD x PAD atoms of DIM features (zero features leave
DIM = 16  # cosine costs unchanged), so each solver compiles once per dtype


@functools.partial(jax.jit, static_argnames=("eps", "solver"))
def _solve(x, xm, y, ym, eps: float, solver) -> tuple:
    prob = make_problem(costs.cosine(x, y), xm, ym, eps)
    out = log_domain(prob) if solver == "log" else solver(prob)
    return out, coupling(prob, out.f, out.g), prob


def _padded(arrays: list[np.ndarray], dtype: str, size: int = PAD) -> tuple:
    out = np.zeros((len(arrays), size, DIM), dtype)
    mask = np.zeros((len(arrays), size), bool)
    for i, a in enumerate(arrays):
        out[i, : len(a), : a.shape[1]], mask[i, : len(a)] = a, True
    return out, mask


def solve(xs: list[np.ndarray], ys: list[np.ndarray], dtype: str = "float32", eps: float = EPS,
          solver=None) -> tuple:
    """Solve padded pairs; returns (output, coupling, problem) as numpy/jax values."""
    with jax.enable_x64(dtype == "float64"):
        x, xm = _padded(xs, dtype)
        y, ym = _padded(ys, dtype)
        return _solve(x, xm, y, ym, eps, solver or Sinkhorn(iterations=ITERS))


def _ours(x: np.ndarray, y: np.ndarray, dtype: str) -> tuple:
    """Coupling [n, m] and rewards [n] of one pair with our solver."""
    out, p, _ = solve([x], [y], dtype)
    n, m = len(x), len(y)
    r = ALPHA * np.exp(-BETA * np.asarray(out.row_cost[0, :n], np.float64))
    return np.asarray(p[0, :n, :m], np.float64), r


def _rewards_from_coupling(p: np.ndarray, c: np.ndarray) -> np.ndarray:
    return ALPHA * np.exp(-BETA * p.shape[0] * np.sum(p * c, axis=1))


CASES = [(40, 40, 5, True), (30, 55, 12, True), (50, 20, 15, False), (1, 17, 3, False)]


@pytest.mark.parametrize("n,m,d,smooth", CASES)
def test_matches_pot_sinkhorn_log(rng: np.random.Generator, n, m, d, smooth) -> None:
    x, y = _pair(rng, n, m, d, smooth)
    xd, yd = x.astype(np.float64), y.astype(np.float64)
    c = 1.0 - (xd @ yd.T) / (np.linalg.norm(xd, axis=1)[:, None] * np.linalg.norm(yd, axis=1)
                             + 1e-8)
    a, b = np.full(n, 1.0 / n), np.full(m, 1.0 / m)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p_pot = ot.sinkhorn(a, b, c, EPS, method="sinkhorn_log", numItermax=ITERS, stopThr=0.0,
                            warn=False)
    r_pot = _rewards_from_coupling(p_pot, c)
    for dtype in ("float64", "float32"):
        p, r = _ours(x, y, dtype)
        np.testing.assert_allclose(p, p_pot, atol=1e-5, rtol=0, err_msg=dtype)
        np.testing.assert_allclose(r, r_pot, atol=1e-5, rtol=0, err_msg=dtype)


@functools.cache
def _ott_solver():
    from ott.geometry import costs as ott_costs
    from ott.geometry import pointcloud
    from ott.problems.linear import linear_problem
    from ott.solvers.linear import sinkhorn as ott_sinkhorn

    solver = ott_sinkhorn.Sinkhorn(threshold=1e-30, min_iterations=ITERS, max_iterations=ITERS)

    @jax.jit
    def run(x, y, a, b):
        geom = pointcloud.PointCloud(x, y, cost_fn=ott_costs.Cosine(), epsilon=EPS)
        return solver(linear_problem.LinearProblem(geom, a, b)).matrix, geom.cost_matrix

    return run


@pytest.mark.parametrize("n,m,d,smooth", CASES[1:3])
def test_matches_ott_jax(rng: np.random.Generator, n, m, d, smooth) -> None:
    x, y = _pair(rng, n, m, d, smooth)
    with jax.enable_x64(True):
        # padded with zero weights (ott's own masking) so that ott compiles once
        xp, xm = _padded([x], "float64")
        yp, ym = _padded([y], "float64")
        p_ott, c_ott = _ott_solver()(xp[0], yp[0], xm[0] / n, ym[0] / m)
        p_ott, c_ott = np.asarray(p_ott)[:n, :m], np.asarray(c_ott)[:n, :m]
    r_ott = _rewards_from_coupling(p_ott, c_ott)
    for dtype in ("float64", "float32"):
        p, r = _ours(x, y, dtype)
        np.testing.assert_allclose(p, p_ott, atol=1e-5, rtol=0, err_msg=dtype)
        np.testing.assert_allclose(r, r_ott, atol=1e-5, rtol=0, err_msg=dtype)


def test_stabilized_equals_log_domain_in_float64(rng: np.random.Generator) -> None:
    xs = [smooth_trajectory(rng, 60, 8), smooth_trajectory(rng, 9, 8)]
    ys = [smooth_trajectory(rng, 45, 8), smooth_trajectory(rng, 64, 8)]
    a, _, _ = solve(xs, ys, "float64")
    b, _, _ = solve(xs, ys, "float64", solver="log")
    for name in ("row_cost", "f", "g"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-12, err_msg=name)


def test_marginals_rows_exact_and_columns_converge(rng: np.random.Generator) -> None:
    xs = [smooth_trajectory(rng, n, 5) for n in (30, 12, 1)]
    ys = [smooth_trajectory(rng, m, 5) for m in (25, 30, 7)]
    out, p, prob = solve(xs, ys, solver=Sinkhorn(iterations=3000, tolerance=1e-3))
    p = np.asarray(p, np.float64)
    np.testing.assert_allclose(p.sum(-1), np.asarray(prob.a), rtol=1e-5)
    col_err = np.abs(p.sum(-2) - np.asarray(prob.b)).sum(-1)
    assert np.all(col_err < 1.1e-3)
    assert np.all(np.asarray(out.error) < 1e-3)
    assert np.all(np.asarray(out.n_iters) < 3000)
    assert np.all(p[~np.asarray(prob.mask)] == 0.0)
    # the default fixed count still gives exact rows, and a uniform coupling for n = 1
    fixed, p, _ = solve(xs, ys)
    p = np.asarray(p, np.float64)
    np.testing.assert_allclose(p.sum(-1), np.asarray(prob.a), rtol=1e-5)
    np.testing.assert_allclose(p[2, 0, :7], 1.0 / 7, rtol=1e-5)
    assert np.all(np.asarray(fixed.n_iters) == ITERS)


def test_tolerance_mode_freezes_converged_problems(rng: np.random.Generator) -> None:
    xs = [smooth_trajectory(rng, 20, 4) for _ in range(2)]
    ys = [smooth_trajectory(rng, 20, 4), xs[1]]  # a hard problem next to an easy one
    solver = Sinkhorn(iterations=2000, tolerance=1e-4)
    both, _, _ = solve(xs, ys, solver=solver)
    solo, _, _ = solve(xs[1:] * 2, ys[1:] * 2, solver=solver)
    n_easy = int(solo.n_iters[0])
    assert n_easy % 10 == 0 and n_easy < int(both.n_iters[0])
    assert int(both.n_iters[1]) == n_easy
    np.testing.assert_allclose(both.row_cost[1], solo.row_cost[0], atol=1e-7)


def test_padded_atoms_values_do_not_matter(rng: np.random.Generator) -> None:
    x, y = smooth_trajectory(rng, 17, 6), smooth_trajectory(rng, 23, 6)
    base, _, _ = solve([x], [y])
    junk_x = np.concatenate([x, np.full((47, 6), 3.0, np.float32)])
    junk_y = np.concatenate([y, rng.normal(size=(41, 6)).astype(np.float32)])
    with jax.enable_x64(False):
        xp, _ = _padded([junk_x], "float32")
        yp, _ = _padded([junk_y], "float32")
        _, xm = _padded([x], "float32")
        _, ym = _padded([y], "float32")
        padded, p, _ = _solve(xp, xm, yp, ym, EPS, Sinkhorn(iterations=ITERS))
    np.testing.assert_array_equal(padded.row_cost, base.row_cost)
    assert np.all(np.asarray(padded.row_cost[0, 17:]) == 0.0)
    assert np.all(np.asarray(p)[0, 17:] == 0.0) and np.all(np.asarray(p)[0, :, 23:] == 0.0)


def test_float32_small_epsilon_is_finite_and_accurate(rng: np.random.Generator) -> None:
    eps = 1e-3
    xs = [smooth_trajectory(rng, 40, 10), smooth_trajectory(rng, 25, 10)]
    ys = [smooth_trajectory(rng, 40, 10), smooth_trajectory(rng, 33, 10)]
    ys[1][:10] = -ys[1][:10]  # far-away states: cosine distances near 2
    out, p, _ = solve(xs, ys, "float32", eps)
    for arr in (out.f, out.g, out.row_cost, out.error, p):
        assert np.all(np.isfinite(np.asarray(arr)))
    ref, _, prob = solve(xs, ys, "float64", eps, solver="log")
    mask = np.asarray(prob.a) > 0
    r = ALPHA * np.exp(-BETA * np.asarray(out.row_cost, np.float64))
    r_ref = ALPHA * np.exp(-BETA * np.asarray(ref.row_cost, np.float64))
    assert np.max(np.abs(r - r_ref)[mask]) < 1e-4
    assert int(np.max(out.n_absorptions)) >= 1  # the stabilisation was needed


def test_plain_kernel_underflows_where_ours_does_not(rng: np.random.Generator) -> None:
    e1 = np.eye(4, dtype=np.float32)[0]
    y = e1 + 0.1 * rng.normal(size=(20, 4)).astype(np.float32)
    x = np.concatenate([y[:10], -y[10:]])  # the last 10 states face away from every expert
    c = np.asarray(costs.cosine(jnp.asarray(x), jnp.asarray(y)))
    assert np.all(np.exp(-c[10:] / np.float32(EPS)) == 0.0)  # a plain float32 kernel row is 0
    out, p, _ = solve([x], [y])
    assert np.all(np.isfinite(np.asarray(out.row_cost)))
    np.testing.assert_allclose(np.asarray(p)[0, :20].sum(-1), 1.0 / 20, rtol=1e-5)
    assert np.all(np.asarray(out.row_cost)[0, 10:20] > 1.5)
