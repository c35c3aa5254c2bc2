"""Batched Sinkhorn solvers for `LinearProblem`s.

Both solvers start from f = g = 0 and, in each iteration, update g (columns) and then
f (rows), so after the last iteration every valid row of the coupling sums exactly to
its weight (the ott-jax / OTR reference order).

`Sinkhorn` (default) works in the kernel domain with stabilisation: it keeps log-domain
offsets (f0, g0), a kernel K = exp((f0 + g0 - C) / eps) and scalings
u = exp((f - f0) / eps), v = exp((g - g0) / eps), so an iteration is two matrix-vector
products instead of two log-sum-exp passes. The first offsets are a c-concave pair shifted
by the log-weights, f0 = phi + eps log a, g0 = psi + eps log b with psi_j = min_i C_ij and
phi_i = min_j (C_ij - psi_j): every entry of K is <= a_i b_j and every valid row and
column attains that bound, so no row or column of K underflows in float32 however small
eps is (a plain exp(-C / eps) kernel does for C > ~1.04 at eps = 0.01). When a scaling
leaves [exp(-tau), exp(tau)], it is absorbed into the offsets and K is rebuilt (one exp
pass); with tau = 25 this happens about 0.2 times per 500 x 500 pair at eps = 0.01.

`log_domain` is the plain log-sum-exp iteration, kept as a reference.
`log_domain` is the plain log-sum-exp iteration, kept as a reference.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jax import Array
from jax.scipy.special import logsumexp

from otr.problem import LinearProblem

PAD_COST = 1e30


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SinkhornOutput:
    """Result of a batched solve.

    f: [B, n] and g: [B, m] dual potentials (0 on padded atoms); row_cost: [B, n] the
    coupling-weighted mean cost of each row, sum_j C_ij P_ij / sum_j P_ij (equal to
    n * sum_j C_ij P_ij since rows are exact); error: [B] L1 column-marginal error at
    the end; n_iters: [B] iterations run; n_absorptions: [B] kernel rebuilds.
    """

    f: Array
    g: Array
    row_cost: Array
    error: Array
    n_iters: Array
    n_absorptions: Array


def coupling(prob: LinearProblem, f: Array, g: Array) -> Array:
    """P_ij = exp((f_i + g_j - C_ij) / eps) on valid entries, 0 on padding."""
    z = (f[..., :, None] + g[..., None, :] - prob.cost) / prob.epsilon
    return jnp.where(prob.mask, jnp.exp(jnp.where(prob.mask, z, 0.0)), 0.0)


def _matvec(k: Array, v: Array) -> Array:
    return jnp.einsum("bij,bj->bi", k, v)


def _rmatvec(k: Array, u: Array) -> Array:
    return jnp.einsum("bij,bi->bj", k, u)


def _safe_log(x: Array, mask: Array) -> Array:
    return jnp.where(mask, jnp.log(jnp.where(mask, x, 1.0)), 0.0)


def _safe_ratio(num: Array, den: Array, mask: Array) -> Array:
    return jnp.where(mask, num / jnp.where(mask, den, 1.0), 0.0)


def _kernel(cost: Array, f0: Array, g0: Array, eps: float) -> Array:
    z = (f0[:, :, None] + g0[:, None, :] - cost) * (1.0 / eps)
    return jnp.exp(jnp.minimum(z, 0.0))


def _col_error(k: Array, u: Array, v: Array, b: Array) -> Array:
    return jnp.sum(jnp.abs(v * _rmatvec(k, u) - b), axis=-1)


@dataclasses.dataclass(frozen=True)
class Sinkhorn:
    """Stabilised kernel-domain Sinkhorn (see module docstring).

    iterations: iterations to run (the maximum if `tolerance` is set).
    tolerance: stop a problem once its L1 column-marginal error < tolerance, checked every
      `check_every` iterations; a stopped problem is frozen while others go on.
    absorb_threshold: tau in nats; a problem is absorbed when any |log u|, |log v| > tau.

    With uniform weights a half-iteration changes a scaling by at most a factor max(n, m),
    and the range check runs after every iteration, so scalings stay below
    exp(tau + 2 log max(n, m)), far from float32 overflow for tau <= 40. Kernel entries
    that underflowed (< 1e-38) at the last rebuild can grow by at most the product of two
    scalings, i.e. to exp(-87 + 2 (tau + log max(n, m))): about 1e-11 for tau = 25 and
    500 steps, against entries of order 1 / (n m).
    """

    iterations: int = 100
    tolerance: float | None = None
    check_every: int = 10
    absorb_threshold: float = 25.0

    def __call__(self, prob: LinearProblem) -> SinkhornOutput:
        eps = prob.epsilon
        rmask, cmask = prob.row_mask, prob.col_mask
        dtype = prob.cost.dtype
        tiny = jnp.asarray(jnp.finfo(dtype).tiny, dtype)
        # Padding enters as a large additive cost (no select over the n x m matrices): its
        # kernel entries are exp(-PAD_COST / eps) = 0 and its weights are 0.
        pad_r = jnp.where(rmask, 0.0, PAD_COST).astype(dtype)
        pad_c = jnp.where(cmask, 0.0, PAD_COST).astype(dtype)
        cost = prob.cost + pad_r[:, :, None] + pad_c[:, None, :]
        psi = jnp.where(cmask, jnp.min(cost, axis=-2), 0.0)
        phi = jnp.where(rmask, jnp.min(cost - psi[:, None, :], axis=-1), 0.0)
        # Offsets (phi + eps log a, psi + eps log b) keep the scalings of order 1; the
        # initial f = 0 is the scaling u = exp(-phi / eps) / a.
        f_init = jnp.where(rmask, phi + eps * _safe_log(prob.a, rmask), 0.0)
        g_init = jnp.where(cmask, psi + eps * _safe_log(prob.b, cmask), 0.0)
        u_init = jnp.where(rmask, jnp.exp(-f_init / eps), 0.0)
        # Padded scalings are 0; the range check sees them as 1.
        fill_r = jnp.where(rmask, 0.0, 1.0).astype(dtype)
        fill_c = jnp.where(cmask, 0.0, 1.0).astype(dtype)
        hi = jnp.asarray(jnp.exp(self.absorb_threshold), dtype)
        lo = jnp.asarray(jnp.exp(-self.absorb_threshold), dtype)
        batch = prob.cost.shape[0]

        def sweep(k: Array, u: Array) -> tuple[Array, Array]:
            # tiny keeps padded entries at 0 / tiny = 0; valid denominators are >> tiny.
            v = prob.b / (_rmatvec(k, u) + tiny)
            u = prob.a / (_matvec(k, v) + tiny)
            return u, v

        def out_of_range(u: Array, v: Array) -> Array:
            uf, vf = u + fill_r, v + fill_c
            bad_u = jnp.any((uf > hi) | (uf < lo), axis=-1)
            bad_v = jnp.any((vf > hi) | (vf < lo), axis=-1)
            return bad_u | bad_v

        def absorb(need: Array, f0: Array, g0: Array, k: Array, u: Array, v: Array) -> tuple:
            # Pairs in `need` move their scalings into the offsets. The kernel is rebuilt
            # for the whole chunk; the other pairs' kernels come out bitwise unchanged
            # (same offsets, same formula), so results do not depend on the chunking.
            nr = need[:, None] & rmask
            nc = need[:, None] & cmask
            f0 = jnp.where(nr, f0 + eps * jnp.log(jnp.where(nr, u, 1.0)), f0)
            g0 = jnp.where(nc, g0 + eps * jnp.log(jnp.where(nc, v, 1.0)), g0)
            u = jnp.where(nr, 1.0, u)
            v = jnp.where(nc, 1.0, v)
            return f0, g0, _kernel(cost, f0, g0, eps), u, v

        def maybe_absorb(need: Array, state: tuple) -> tuple:
            f0, g0, k, u, v, n_abs = state
            f0, g0, k, u, v = jax.lax.cond(
                jnp.any(need), lambda a: absorb(need, *a), lambda a: a, (f0, g0, k, u, v)
            )
            return f0, g0, k, u, v, n_abs + need.astype(jnp.int32)

        k_init = _kernel(cost, f_init, g_init, eps)
        n_abs = jnp.zeros((batch,), jnp.int32)
        if self.tolerance is None:
            def fixed_step(_: Array, state: tuple) -> tuple:
                f0, g0, k, u, v, n_abs = state
                u, v = sweep(k, u)
                return maybe_absorb(out_of_range(u, v), (f0, g0, k, u, v, n_abs))

            state = (f_init, g_init, k_init, u_init, jnp.zeros_like(psi), n_abs)
            f0, g0, k, u, v, n_abs = jax.lax.fori_loop(0, self.iterations, fixed_step, state)
            n_it = jnp.full((batch,), self.iterations, jnp.int32)
        else:
            tol = self.tolerance

            def cond(carry: tuple) -> Array:
                it, state, done, _ = carry
                return (it < self.iterations) & ~jnp.all(done)

            def tol_step(carry: tuple) -> tuple:
                it, (f0, g0, k, u, v, n_abs), done, n_it = carry
                u_new, v_new = sweep(k, u)
                u = jnp.where(done[:, None], u, u_new)
                v = jnp.where(done[:, None], v, v_new)
                n_it = jnp.where(done, n_it, it + 1)
                done = jax.lax.cond(
                    (it + 1) % self.check_every == 0,
                    lambda d: d | (_col_error(k, u, v, prob.b) < tol),
                    lambda d: d,
                    done,
                )
                need = out_of_range(u, v) & ~done
                return it + 1, maybe_absorb(need, (f0, g0, k, u, v, n_abs)), done, n_it

            carry = (
                jnp.asarray(0, jnp.int32),
                (f_init, g_init, k_init, u_init, jnp.zeros_like(psi), n_abs),
                jnp.zeros((batch,), bool),
                jnp.zeros((batch,), jnp.int32),
            )
            _, (f0, g0, k, u, v, n_abs), _, n_it = jax.lax.while_loop(cond, tol_step, carry)
        # After the last row update u_i = a_i / (K v)_i, so the row cost is a K v-weighted
        # mean of C over the row: sum_j C_ij K_ij v_j / sum_j K_ij v_j.
        row_cost = _safe_ratio(_matvec(cost * k, v), _matvec(k, v), rmask)
        f = jnp.where(rmask, f0 + eps * _safe_log(u, rmask), 0.0)
        g = jnp.where(cmask, g0 + eps * _safe_log(v, cmask), 0.0)
        error = _col_error(k, u, v, prob.b)
        return SinkhornOutput(f, g, row_cost, error, n_it, n_abs)


def log_domain(
    prob: LinearProblem,
    iterations: int = 100,
    tolerance: float | None = None,
    check_every: int = 10,
) -> SinkhornOutput:
    """Plain log-domain Sinkhorn (two log-sum-exp passes per iteration); a reference."""
    eps = prob.epsilon
    rmask, cmask, mask = prob.row_mask, prob.col_mask, prob.mask
    neg = jnp.asarray(-jnp.inf, prob.cost.dtype)
    loga = jnp.where(rmask, jnp.log(jnp.where(rmask, prob.a, 1.0)), 0.0)
    logb = jnp.where(cmask, jnp.log(jnp.where(cmask, prob.b, 1.0)), 0.0)
    neg_c = jnp.where(mask, -prob.cost / eps, neg)

    def update(f: Array, g: Array) -> tuple[Array, Array]:
        g = jnp.where(cmask, eps * (logb - logsumexp(neg_c + f[..., :, None] / eps, axis=-2)), 0.0)
        f = jnp.where(rmask, eps * (loga - logsumexp(neg_c + g[..., None, :] / eps, axis=-1)), 0.0)
        return f, g

    def col_error(f: Array, g: Array) -> Array:
        return jnp.sum(jnp.abs(jnp.sum(coupling(prob, f, g), axis=-2) - prob.b), axis=-1)

    batch = prob.cost.shape[0]
    f = jnp.zeros(prob.a.shape, prob.cost.dtype)
    g = jnp.zeros(prob.b.shape, prob.cost.dtype)
    n_it = jnp.zeros((batch,), jnp.int32)
    done = jnp.zeros((batch,), bool)

    def step(it: Array, carry: tuple) -> tuple:
        f, g, done, n_it = carry
        f_new, g_new = update(f, g)
        f = jnp.where(done[:, None], f, f_new)
        g = jnp.where(done[:, None], g, g_new)
        n_it = jnp.where(done, n_it, it + 1)
        if tolerance is not None:
            check = (it + 1) % check_every == 0
            done = jax.lax.cond(
                check, lambda _: done | (col_error(f, g) < tolerance), lambda _: done, None
            )
        return f, g, done, n_it

    f, g, done, n_it = jax.lax.fori_loop(0, iterations, step, (f, g, done, n_it))
    p = coupling(prob, f, g)
    row_cost = _safe_ratio(jnp.sum(p * prob.cost, axis=-1), jnp.sum(p, axis=-1), rmask)
    return SinkhornOutput(f, g, row_cost, col_error(f, g), n_it, jnp.zeros_like(n_it))
