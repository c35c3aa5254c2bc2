"""OTR labelling speed on a problem the paper's size, against the reference procedure and POT.

One synthetic problem: 100 trajectories and 10 experts of 500 steps with 12-16-D smooth
states, cosine cost, eps = 0.01, exactly 100 Sinkhorn iterations, alpha = 5, beta = 1.
In the same run it times

  (a) ours: `otr.otr_rewards` (stabilised kernel-domain Sinkhorn, float32), whole problem;
  (b) the OTR reference procedure: ott-jax `Sinkhorn` on a `PointCloud` with
      `costs.Cosine()`, jitted and vmapped over the 10 experts, a Python loop over the
      trajectories, threshold 1e-9 and max_iterations 100 as in the reference code;
  (c) POT: `ot.sinkhorn(..., method="sinkhorn_log")`, one pair at a time;

and reports the max abs reward difference of each against a float64 log-domain Sinkhorn
(written here, independent of the package). (b), (c) and the float64 reference are slow,
so they run on a subset of trajectories (see the options); their full-problem times are
extrapolated linearly, which the output says. Ours is also compared on all trajectories
with our own solver in float64 (equal to the log-domain iteration to 1e-12 in the tests).

Run: .venv/bin/python benchmarks/otr_speed.py
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from otr import OTRConfig, otr_rewards

ALPHA, BETA, EPS, ITERS = 5.0, 1.0, 0.01, 100


def smooth_states(rng: np.random.Generator, steps: int, dim: int) -> np.ndarray:
    """A smooth curve: a few random sinusoids per dimension plus an offset."""
    t = np.linspace(0.0, 1.0, steps)[:, None]
    x = 0.5 * rng.normal(size=(1, dim))
    for _ in range(3):
        freq = rng.uniform(0.2, 2.0, (1, dim))
        x = x + rng.uniform(0.2, 1.0, (1, dim)) * np.sin(2 * np.pi * freq * t
                                                          + rng.uniform(0, 2 * np.pi, (1, dim)))
    return x


def make_problem(seed: int, n_traj: int, n_exp: int, steps: int, dim: int | None):
    """Experts, and trajectories of which half are perturbed, time-shifted expert copies."""
    rng = np.random.default_rng(seed)
    dim = dim or int(rng.integers(12, 17))
    experts = np.stack([smooth_states(rng, steps, dim) for _ in range(n_exp)])
    trajs = []
    for i in range(n_traj):
        if i % 2 == 0:
            base = np.roll(experts[rng.integers(n_exp)], int(rng.integers(-50, 50)), axis=0)
            trajs.append(base + 0.3 * smooth_states(rng, steps, dim)
                         + 0.05 * rng.normal(size=(steps, dim)))
        else:
            trajs.append(smooth_states(rng, steps, dim))
    return np.stack(trajs).astype(np.float32), experts.astype(np.float32), dim


def top1(rewards: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """rewards [B, E, T] -> rewards of the best expert [B, T], winner [B]."""
    winner = rewards.sum(-1).argmax(-1)
    return rewards[np.arange(len(rewards)), winner], winner


def float64_reference(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Plain float64 log-domain Sinkhorn (g then f, 100 iterations) -> top-1 rewards."""
    from jax.scipy.special import logsumexp

    def one(xi: jax.Array, yj: jax.Array) -> jax.Array:
        dots = xi @ yj.T
        norms = jnp.linalg.norm(xi, axis=1)[:, None] * jnp.linalg.norm(yj, axis=1)[None, :]
        c = jnp.clip(1.0 - dots / (norms + 1e-8), 0.0, 2.0)
        la, lb = -jnp.log(xi.shape[0]), -jnp.log(yj.shape[0])

        def body(_: int, fg: tuple) -> tuple:
            f, g = fg
            g = EPS * lb - EPS * logsumexp((f[:, None] - c) / EPS, axis=0)
            f = EPS * la - EPS * logsumexp((g[None, :] - c) / EPS, axis=1)
            return f, g

        f, g = jax.lax.fori_loop(0, ITERS, body, (jnp.zeros(c.shape[0]), jnp.zeros(c.shape[1])))
        p = jnp.exp((f[:, None] + g[None, :] - c) / EPS)
        return ALPHA * jnp.exp(-BETA * c.shape[0] * jnp.sum(p * c, axis=1))

    with jax.enable_x64(True):
        fn = jax.jit(jax.vmap(one, in_axes=(None, 0)))
        y64 = jnp.asarray(y, jnp.float64)
        rewards = np.stack([np.asarray(fn(jnp.asarray(xi, jnp.float64), y64)) for xi in x])
    return top1(rewards)


def ott_reference(x: np.ndarray, y: np.ndarray, repeats: int):
    """The reference procedure; returns (median seconds per trajectory, rewards, winners)."""
    from ott.geometry import costs, pointcloud
    from ott.problems.linear import linear_problem
    from ott.solvers.linear import sinkhorn

    solver = sinkhorn.Sinkhorn(threshold=1e-9, max_iterations=ITERS)

    def one(xi: jax.Array, yj: jax.Array) -> jax.Array:
        geom = pointcloud.PointCloud(xi, yj, cost_fn=costs.Cosine(), epsilon=EPS)
        out = solver(linear_problem.LinearProblem(geom))
        cbar = xi.shape[0] * jnp.sum(out.matrix * geom.cost_matrix, axis=1)
        return ALPHA * jnp.exp(-BETA * cbar)

    fn = jax.jit(jax.vmap(one, in_axes=(None, 0)))
    yj = jnp.asarray(y)
    jax.block_until_ready(fn(jnp.asarray(x[0]), yj))  # compile
    per_traj, rewards = [], []
    for _ in range(repeats):
        rewards = []
        for xi in x:
            t0 = time.perf_counter()
            rewards.append(np.asarray(fn(jnp.asarray(xi), yj)))  # device_get per trajectory
            per_traj.append(time.perf_counter() - t0)
    best, winner = top1(np.stack(rewards))
    return float(np.median(per_traj)), best, winner


def pot_reference(x: np.ndarray, y: np.ndarray):
    """POT log-domain Sinkhorn pair by pair; returns (median s per pair, rewards, winners)."""
    import ot

    per_pair, rewards = [], np.zeros((len(x), len(y), x.shape[1]))
    for i, xi in enumerate(x.astype(np.float64)):
        for j, yj in enumerate(y.astype(np.float64)):
            t0 = time.perf_counter()
            c = ot.dist(xi, yj, metric="cosine")
            a, b = np.full(len(xi), 1 / len(xi)), np.full(len(yj), 1 / len(yj))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                p = ot.sinkhorn(a, b, c, EPS, method="sinkhorn_log", numItermax=ITERS,
                                stopThr=0.0, warn=False)
            rewards[i, j] = ALPHA * np.exp(-BETA * len(xi) * np.sum(p * c, axis=1))
            per_pair.append(time.perf_counter() - t0)
    best, winner = top1(rewards)
    return float(np.median(per_pair)), best, winner


def run_ours(x: np.ndarray, y: np.ndarray, config: OTRConfig, repeats: int):
    xm, ym = np.ones(x.shape[:2], bool), np.ones(y.shape[:2], bool)
    t0 = time.perf_counter()
    out = otr_rewards(x, xm, y, ym, config)
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = otr_rewards(x, xm, y, ym, config)
        times.append(time.perf_counter() - t0)
    return first, times, out


def fmt_s(seconds: float) -> str:
    return f"{seconds * 1e3:.0f} ms" if seconds < 1 else f"{seconds:.2f} s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trajectories", type=int, default=100)
    parser.add_argument("--experts", type=int, default=10)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--dim", type=int, default=None, help="default: 12..16 from the seed")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--ott-trajectories", type=int, default=3,
                        help="trajectories timed for (b), extrapolated linearly")
    parser.add_argument("--pot-trajectories", type=int, default=1,
                        help="trajectories (x all experts) timed for (c), extrapolated")
    parser.add_argument("--reference-trajectories", type=int, default=10,
                        help="trajectories solved by the float64 log-domain reference")
    args = parser.parse_args()

    x, y, dim = make_problem(args.seed, args.trajectories, args.experts, args.steps, args.dim)
    n_pairs = len(x) * len(y)
    load0 = os.getloadavg()[0]
    print(f"OTR labelling benchmark: {len(x)} trajectories x {len(y)} experts x {args.steps} "
          f"steps, {dim}-D states, cosine cost, eps={EPS}, {ITERS} iterations, alpha={ALPHA}, "
          f"beta={BETA}")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"jax {jax.__version__} on {jax.default_backend()}; 1-min load average at start "
          f"{load0:.2f}")

    config = OTRConfig()
    first, times, ours = run_ours(x, y, config, args.repeats)
    t_ours = float(np.median(times))
    _, _, ours64 = run_ours(x, y, OTRConfig(dtype="float64"), 0)

    k = min(args.reference_trajectories, len(x))
    ref_r, ref_w = float64_reference(x[:k], y)
    k_ott = min(args.ott_trajectories, k)
    t_ott, ott_r, ott_w = ott_reference(x[:k_ott], y, args.repeats)
    k_pot = min(args.pot_trajectories, k)
    t_pot, pot_r, pot_w = pot_reference(x[:k_pot], y)

    def diff(r: np.ndarray, w: np.ndarray, n: int) -> str:
        return (f"{np.max(np.abs(r[:n] - ref_r[:n])):.1e} ({n} traj; "
                f"winner same {int(np.sum(w[:n] == ref_w[:n]))}/{n})")

    full_ott = t_ott * len(x)
    full_pot = t_pot * n_pairs
    rows = [
        ("(a) ours, float32", f"all {n_pairs} pairs, median of {len(times)}", fmt_s(t_ours),
         fmt_s(t_ours), "1.0x", diff(ours.rewards, ours.expert_index, k)),
        ("(b) reference: ott-jax", f"{k_ott} traj x {len(y)} experts, median/traj",
         fmt_s(t_ott) + "/traj", f"{fmt_s(full_ott)} (x{len(x)}, extrapolated)",
         f"{full_ott / t_ours:.0f}x", diff(ott_r, ott_w, k_ott)),
        ("(c) POT sinkhorn_log", f"{k_pot * len(y)} pairs, median/pair",
         fmt_s(t_pot) + "/pair", f"{fmt_s(full_pot)} (x{n_pairs}, extrapolated)",
         f"{full_pot / t_ours:.0f}x", diff(pot_r, pot_w, k_pot)),
    ]
    header = ("method", "timed on", "median", "full problem", "ours faster by",
              "max |reward diff| vs float64 log-domain")
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    print()
    for r in [header, *rows]:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)))
    print()
    all_diff = np.max(np.abs(ours.rewards - ours64.rewards))
    print(f"ours: first call (with compilation) {fmt_s(first)}; runs "
          + ", ".join(fmt_s(t) for t in times)
          + f"; kernel rebuilds per pair {ours.n_absorptions.mean():.2f} (max "
          f"{ours.n_absorptions.max()}); max |reward diff| float32 vs our float64 solver on all "
          f"{len(x)} trajectories {all_diff:.1e} (winner same "
          f"{int(np.sum(ours.expert_index == ours64.expert_index))}/{len(x)})")
    print(f"targets: ours <= 5 s: {'met' if t_ours <= 5 else 'NOT met'}; >= 20x faster than "
          f"(b): {'met' if full_ott / t_ours >= 20 else 'NOT met'}; max |reward diff| <= 1e-4: "
          f"{'met' if np.max(np.abs(ours.rewards[:k] - ref_r)) <= 1e-4 else 'NOT met'}")
    print(f"1-min load average at end {os.getloadavg()[0]:.2f} (other processes slow all rows)")


if __name__ == "__main__":
    main()
