"""IQL training speed on this machine: our JAX learner (1 and 10 seeds), d3rlpy's IQL (torch) or,
where d3rlpy is missing, an equivalent torch eager update, and a matmul roofline.

Same synthetic data and sizes everywhere: obs 15, action 3, 50k transitions, batch 256, hidden
(256, 256), twin Q + V + Gaussian actor, Adam. Prints a Markdown table of medians.

    PYTHONPATH=. .venv/bin/python benchmarks/iql_speed.py [--repeats 5] [--seconds 4] [--json F]
        [--layouts 1x2x2 2x1x1 2x2x1] [--pairs 2 10] [--learners] [--rates]

`--layouts` also times seed layouts side by side: PxSxT is P processes at once, each
vmapping S seeds on T XLA threads pinned to T cores of its own (with T = 1, XLA runs
single-threaded); a layout's rate is the sum of its processes' medians, in seed-steps/s.

`--pairs S` times 1xSxC and CxSx1, C this machine's cores. `--rates` stores the layout
that training commands use on this machine in its entry of benchmarks/rates.json
(`iql_threads`: 1 for single-threaded processes side by side, 0 for one process on every
core), chosen by `choose_layout`: single-threaded processes only where they beat one process
on every core, each vmapping as many seeds, by `LAYOUT_MARGIN` or more. The thread count
does not change a run's numbers (tests/iql/test_iql_threads.py); how many seeds a process
vmaps does, so it stays the profile's (its stages' seeds).

`--learners` times every learner of iql.registry (default hyper-parameters, 2 seeds, each
in a fresh process) in the order IQL, the others, IQL again, and with `--rates` stores each
one's median rate over IQL's as `vectorised_rate_ratios`, by which pipeline.run.estimate and
make status time those learners instead of at IQL's rate.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from infra.atomic import save_json  # noqa: E402
from infra.machine import RATES_FILE, machine_kind, xla_thread_flags  # noqa: E402

OBS, ACT, N, BATCH, HIDDEN = 15, 3, 50_000, 256, (256, 256)


# ----------------------------------------------------------------------------- FLOP count
def mlp_flops(sizes: tuple[int, ...], batch: int, backward: bool) -> int:
    """Matmul FLOPs (2 per multiply-add) of an MLP forward, plus its backward: weight gradients
    of every layer and input gradients of every layer but the first."""
    layers = list(zip(sizes[:-1], sizes[1:], strict=True))
    fwd = sum(2 * batch * i * o for i, o in layers)
    if not backward:
        return fwd
    return fwd + fwd + sum(2 * batch * i * o for i, o in layers[1:])


def iql_update_flops(obs: int = OBS, act: int = ACT, hidden=HIDDEN, batch: int = BATCH) -> dict:
    """FLOPs of one IQL update as iql.learner.update runs it (official order)."""
    q = (obs + act, *hidden, 1)
    v = (obs, *hidden, 1)
    pi = (obs, *hidden, act)
    parts = {
        "target twin Q forward": 2 * mlp_flops(q, batch, False),
        "V forward+backward": mlp_flops(v, batch, True),
        "updated V forward at s and s'": mlp_flops(v, 2 * batch, False),
        "actor forward+backward": mlp_flops(pi, batch, True),
        "twin Q forward+backward": 2 * mlp_flops(q, batch, True),
    }
    trained_only = (parts["V forward+backward"] + parts["actor forward+backward"]
                    + parts["twin Q forward+backward"])
    return {"parts": parts, "total": sum(parts.values()), "trained_nets_only": trained_only}


# ----------------------------------------------------------------------------- timing helpers
CPU_RATES: dict[str, list[float]] = {}


def timed(run: Callable[[], int], repeats: int, seconds: float) -> tuple[float, list[float]]:
    """Median items/s of `run()` (returns items done) over `repeats` windows of ~`seconds`;
    the items per process CPU-second of each window go to CPU_RATES["last"]."""
    run()  # warm-up (compilation)
    rates, cpu = [], []
    for _ in range(repeats):
        done, t0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < seconds:
            done += run()
        rates.append(done / (time.perf_counter() - t0))
        cpu.append(done / max(time.process_time() - c0, 1e-9))
    CPU_RATES["last"] = cpu
    return statistics.median(rates), rates


def synthetic(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "observations": rng.normal(size=(N, OBS)).astype(np.float32),
        "actions": rng.uniform(-1, 1, (N, ACT)).astype(np.float32),
        "rewards": rng.normal(size=N).astype(np.float32),
        "terminals": (rng.uniform(size=N) < 0.002),
        "next_observations": rng.normal(size=(N, OBS)).astype(np.float32),
    }


# ----------------------------------------------------------------------------- seed layouts
@dataclasses.dataclass(frozen=True)
class Layout:
    """P processes at once, each vmapping S seeds on T threads."""

    processes: int
    seeds: int
    threads: int

    @property
    def name(self) -> str:
        return f"{self.processes}x{self.seeds}x{self.threads}"


def parse_layout(text: str, cores: int) -> Layout:
    """`PxSxT` (positive integers, P x T at most `cores`); ValueError naming the problem."""
    parts = text.split("x")
    if len(parts) != 3 or not all(p.isdigit() and int(p) > 0 for p in parts):
        raise ValueError(f"layout {text!r}: expected PxSxT, three positive integers")
    layout = Layout(*(int(p) for p in parts))
    if layout.processes * layout.threads > cores:
        raise ValueError(f"layout {text!r} needs {layout.processes * layout.threads} cores, "
                         f"this machine has {cores}")
    return layout


def layout_cores(layout: Layout, cores: list[int]) -> list[list[int]]:
    """The cores each process of `layout` is pinned to: consecutive blocks of T."""
    t = layout.threads
    return [cores[i * t:(i + 1) * t] for i in range(layout.processes)]


LAYOUT_MARGIN = 0.10  # single-threaded processes must be this much faster to be chosen


def choose_layout(rates: dict[str, float], cores: int,
                  margin: float = LAYOUT_MARGIN) -> dict | None:
    """From measured layout rates (name PxSxT -> seed-steps/s), the machine's layout: for each
    S timed both as 1xSx`cores` and as `cores`xSx1, the single-threaded one where it is at
    least `margin` faster. Returns {"iql_threads", "iql_process_share", "iql_layout_gains"}, where
    the share is one process's rate in that layout over the one-process rate; None where no
    such pair was timed. Several pairs: single-threaded only if every pair says so."""
    pairs = []
    for name, rate in rates.items():
        p, s, t = (int(x) for x in name.split("x"))
        wide = rates.get(f"1x{s}x{cores}")
        if (p, t) == (cores, 1) and wide:
            pairs.append((f"{name} vs 1x{s}x{cores}", rate / wide))
    if not pairs:
        return None
    single = all(gain >= 1 + margin for _, gain in pairs)
    share = min(gain for _, gain in pairs) / cores if single else 1.0
    return {"iql_threads": 1 if single else 0, "iql_process_share": round(share, 4),
            "iql_layout_gains": {what: round(gain, 4) for what, gain in pairs}}


def store_layout(rates: dict[str, float], cores: int, path: Path = RATES_FILE) -> dict:
    """Write `choose_layout`'s choice into this machine's entry of `path` (which
    benchmarks/paper_slice.py made); ValueError naming what is missing."""
    chosen = choose_layout(rates, cores)
    if chosen is None:
        raise ValueError(f"--rates needs a layout timed both as 1xSx{cores} and {cores}xSx1")
    store_entry({**chosen, "iql_layouts": {k: round(v, 2) for k, v in sorted(rates.items())},
                 "iql_layouts_measured": time.strftime("%Y-%m-%d")}, path)
    return chosen


def store_entry(fields: dict, path: Path = RATES_FILE) -> None:
    """Update this machine's entry of `path` (which benchmarks/paper_slice.py made) with
    `fields`; ValueError if it has none."""
    stored = json.loads(path.read_text()) if path.is_file() else {}
    if machine_kind() not in stored:
        raise ValueError(f"{path}: no entry {machine_kind()!r}; run benchmarks/paper_slice.py "
                         "first")
    stored[machine_kind()].update(fields)
    save_json(path, stored)


def bench_layout(layout: Layout, repeats: int, seconds: float) -> dict:
    """Time `layout`'s processes at once; each reports its own windows."""
    cores = sorted(os.sched_getaffinity(0))
    procs = []
    for pinned in layout_cores(layout, cores):
        env = {**os.environ, "XLA_FLAGS": xla_thread_flags(layout.threads),
               "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[1]),
                                              os.environ.get("PYTHONPATH", "")])}
        cmd = ["taskset", "-c", ",".join(map(str, pinned)), sys.executable, __file__,
               "--only", f"ours:{layout.seeds}", "--repeats", str(repeats),
               "--seconds", str(seconds)]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env))
    outs = [json.loads(proc.communicate()[0].strip().splitlines()[-1]) for proc in procs]
    if any(proc.returncode for proc in procs):
        raise RuntimeError(f"layout {layout.name}: a process failed")
    medians = [statistics.median(o["per_s"]) for o in outs]
    return {"layout": dataclasses.asdict(layout), "per_process": medians,
            "seed_steps_per_s": sum(medians)}


# ----------------------------------------------------------------------------- ours (JAX)
def bench_ours(arrays, n_seeds: int, repeats: int, seconds: float) -> tuple[float, list[float]]:
    import jax
    import jax.numpy as jnp

    from iql import learner
    from iql.config import IQLConfig

    setup = learner.Setup(IQLConfig(batch_size=BATCH, hidden_dims=HIDDEN), 1_000_000)
    data = learner.Batch(
        jnp.asarray(arrays["observations"]), jnp.asarray(arrays["actions"]),
        jnp.asarray(arrays["rewards"]), jnp.asarray(1.0 - arrays["terminals"], jnp.float32),
        jnp.asarray(arrays["next_observations"]))
    k = max(10, 200 // n_seeds)  # updates per compiled call
    fn = learner.make_train_fn(setup)
    box = [learner.init_states(setup, list(range(n_seeds)), OBS, ACT)]

    def run() -> int:
        box[0], _ = fn(box[0], data, k)
        jax.block_until_ready(box[0])
        return k * n_seeds

    return timed(run, repeats, seconds)


def bench_learner(arrays, name: str, n_seeds: int, repeats: int, seconds: float
                  ) -> tuple[float, list[float]]:
    """Seed-steps/s of one learner of iql.registry (its default hyper-parameters) through
    its OfflineLearner interface, on the same data and seeds as `bench_ours`."""
    import jax
    import jax.numpy as jnp

    from iql import learner
    from iql.registry import learner_spec, make_learner

    fit = make_learner(name, learner_spec(name).config(), 1_000_000)
    data = learner.Batch(
        jnp.asarray(arrays["observations"]), jnp.asarray(arrays["actions"]),
        jnp.asarray(arrays["rewards"]), jnp.asarray(1.0 - arrays["terminals"], jnp.float32),
        jnp.asarray(arrays["next_observations"]))
    k = max(10, 200 // n_seeds)
    box = [fit.init(list(range(n_seeds)), OBS, ACT)]

    def run() -> int:
        box[0], _ = fit.train(box[0], data, k)
        jax.block_until_ready(box[0])
        return k * n_seeds

    return timed(run, repeats, seconds)


def learner_ratios(rates: dict[str, list[float]]) -> dict[str, float]:
    """Each learner's median rate over IQL's, from rates timed as IQL, the others, IQL again
    (`rates["iql"]` holds both IQL windows), so that a load that drifts during the run
    shifts both sides alike."""
    iql = statistics.median(rates["iql"])
    return {name: round(statistics.median(r) / iql, 4) for name, r in rates.items()
            if name != "iql"}


# ----------------------------------------------------------------------------- d3rlpy
def bench_d3rlpy(arrays, repeats: int, seconds: float) -> tuple[float, list[float], str]:
    import d3rlpy

    timeouts = np.zeros(N, bool)
    timeouts[499::500] = True
    timeouts &= ~arrays["terminals"]
    timeouts[-1] = not arrays["terminals"][-1]
    dataset = d3rlpy.dataset.MDPDataset(
        observations=arrays["observations"], actions=arrays["actions"],
        rewards=arrays["rewards"], terminals=arrays["terminals"].astype(np.float32),
        timeouts=timeouts.astype(np.float32))
    enc = d3rlpy.models.encoders.VectorEncoderFactory(hidden_units=list(HIDDEN))
    algo = d3rlpy.algos.IQLConfig(
        batch_size=BATCH, actor_encoder_factory=enc, critic_encoder_factory=enc,
        value_encoder_factory=enc, expectile=0.7, weight_temp=3.0, max_weight=100.0,
    ).create(device="cpu:0")
    algo.build_with_dataset(dataset)
    batches = [dataset.sample_transition_batch(BATCH) for _ in range(32)]
    i = [0]

    def run() -> int:
        algo.update(batches[i[0] % len(batches)])
        i[0] += 1
        return 1

    med, rates = timed(run, repeats, seconds)
    return med, rates, d3rlpy.__version__


# ----------------------------------------------------------------------------- torch eager
def bench_torch_eager(arrays, repeats: int, seconds: float) -> tuple[float, list[float]]:
    """An equivalent IQL update in plain torch (official order), used when d3rlpy is missing."""
    import torch
    from torch import nn

    def mlp(i, o):
        return nn.Sequential(nn.Linear(i, HIDDEN[0]), nn.ReLU(), nn.Linear(HIDDEN[0], HIDDEN[1]),
                             nn.ReLU(), nn.Linear(HIDDEN[1], o))

    q1, q2, v, pi = mlp(OBS + ACT, 1), mlp(OBS + ACT, 1), mlp(OBS, 1), mlp(OBS, ACT)
    tq1, tq2 = mlp(OBS + ACT, 1), mlp(OBS + ACT, 1)
    tq1.load_state_dict(q1.state_dict())
    tq2.load_state_dict(q2.state_dict())
    log_std = nn.Parameter(torch.zeros(ACT))
    opt_q = torch.optim.Adam([*q1.parameters(), *q2.parameters()], lr=3e-4)
    opt_v = torch.optim.Adam(v.parameters(), lr=3e-4)
    opt_pi = torch.optim.Adam([*pi.parameters(), log_std], lr=3e-4)
    t = {k: torch.as_tensor(np.asarray(a, np.float32)) for k, a in arrays.items()}
    gen = torch.Generator().manual_seed(0)

    def update() -> None:
        idx = torch.randint(0, N, (BATCH,), generator=gen)
        s, a, r = t["observations"][idx], t["actions"][idx], t["rewards"][idx]
        m, s2 = 1.0 - t["terminals"][idx], t["next_observations"][idx]
        sa = torch.cat([s, a], 1)
        with torch.no_grad():
            tq = torch.min(tq1(sa), tq2(sa)).squeeze(1)
        diff = tq - v(s).squeeze(1)
        w = torch.where(diff > 0, 0.7, 0.3)
        opt_v.zero_grad()
        (w * diff**2).mean().backward()
        opt_v.step()
        with torch.no_grad():
            vv = v(torch.cat([s, s2], 0)).squeeze(1)
            weight = torch.exp(3.0 * (tq - vv[:BATCH])).clamp(max=100.0)
            y = r + 0.99 * m * vv[BATCH:]
        dist = torch.distributions.Normal(torch.tanh(pi(s)), log_std.clamp(-5, 2).exp())
        opt_pi.zero_grad()
        (-(weight * dist.log_prob(a).sum(1)).mean()).backward()
        opt_pi.step()
        opt_q.zero_grad()
        (((q1(sa).squeeze(1) - y) ** 2).mean() + ((q2(sa).squeeze(1) - y) ** 2).mean()).backward()
        opt_q.step()
        with torch.no_grad():
            for tp, p in zip([*tq1.parameters(), *tq2.parameters()],
                             [*q1.parameters(), *q2.parameters()], strict=True):
                tp.lerp_(p, 0.005)

    def run() -> int:
        update()
        return 1

    return timed(run, repeats, seconds)


# ----------------------------------------------------------------------------- matmul
def bench_matmul(repeats: int) -> dict[str, float]:
    import jax
    import jax.numpy as jnp

    out = {}
    key = jax.random.PRNGKey(0)
    for name, (m, k, n) in {"XLA 256x256x256": (256, 256, 256),
                            "XLA 2560x256x256": (2560, 256, 256)}.items():
        a, b = jax.random.normal(key, (m, k)), jax.random.normal(key, (k, n))
        f = jax.jit(jnp.matmul)
        f(a, b).block_until_ready()
        reps = max(1, int(2e9 / (2 * m * k * n)))
        rates = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(reps):
                r = f(a, b)
            r.block_until_ready()
            rates.append(2 * m * k * n * reps / (time.perf_counter() - t0) / 1e9)
        out[name] = statistics.median(rates)
    a = np.random.default_rng(0).random((1024, 1024), dtype=np.float32)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(10):
            a @ a
        rates.append(2 * 1024**3 * 10 / (time.perf_counter() - t0) / 1e9)
    out["numpy (BLAS) 1024^3"] = statistics.median(rates)
    return out


def run_one(what: str, repeats: int, seconds: float) -> dict:
    """Time one contender in this process: 'ours:<seeds>', 'd3rlpy', 'torch' or 'matmul'."""
    arrays = synthetic()
    if what.startswith("learner:"):
        _, name, seeds = what.split(":")
        med, rates = bench_learner(arrays, name, int(seeds), repeats, seconds)
        return {"per_s": rates, "per_cpu_s": CPU_RATES["last"]}
    if what.startswith("ours:"):
        med, rates = bench_ours(arrays, int(what.split(":")[1]), repeats, seconds)
        return {"per_s": rates, "per_cpu_s": CPU_RATES["last"]}
    if what == "d3rlpy":
        try:
            med, rates, version = bench_d3rlpy(arrays, repeats, seconds)
        except ImportError as exc:
            return {"missing": str(exc)}
        return {"per_s": rates, "per_cpu_s": CPU_RATES["last"], "version": version}
    if what == "torch":
        med, rates = bench_torch_eager(arrays, repeats, seconds)
        return {"per_s": rates, "per_cpu_s": CPU_RATES["last"]}
    if what == "matmul":
        return bench_matmul(repeats)
    raise ValueError(what)


def in_subprocess(what: str, repeats: int, seconds: float) -> dict:
    """Run one contender in a fresh interpreter, so JAX's and torch's thread pools never share
    a process (torch's OpenMP threads spin and slow XLA down, and the reverse)."""
    cmd = [sys.executable, __file__, "--only", what, "--repeats", str(repeats),
           "--seconds", str(seconds)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=4.0, help="length of one timing window")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 10])
    ap.add_argument("--torch-eager", action="store_true",
                    help="also time the plain torch eager update when d3rlpy is present")
    ap.add_argument("--layouts", nargs="*", default=[], metavar="PxSxT",
                    help="also time these seed layouts side by side (see the docstring)")
    ap.add_argument("--json", default=None, help="also write the results here")
    ap.add_argument("--pairs", type=int, nargs="*", default=[], metavar="S",
                    help="also time 1xSxC and CxSx1 for each S, C this machine's cores")
    ap.add_argument("--learners", action="store_true",
                    help="also time every learner of iql.registry against IQL (2 seeds)")
    ap.add_argument("--rates", action="store_true",
                    help="store the chosen layout and the learners' rates over IQL's in "
                         "this machine's entry of benchmarks/rates.json (see the docstring)")
    ap.add_argument("--only", default=None, help=argparse.SUPPRESS)  # internal: one contender
    args = ap.parse_args()
    if args.only:
        print(json.dumps(run_one(args.only, args.repeats, args.seconds)))
        return

    cores = len(os.sched_getaffinity(0))
    try:
        layouts = [parse_layout(text, cores) for text in args.layouts]
        layouts += [parse_layout(f"{p}x{s}x{t}", cores) for s in args.pairs
                    for p, t in ((1, cores), (cores, 1))]
    except ValueError as error:
        ap.error(str(error))
    if args.rates and not args.learners and choose_layout({x.name: 1.0 for x in layouts},
                                                          cores) is None:
        ap.error(f"--rates needs --learners or a layout timed both as 1xSx{cores} and "
                 f"{cores}xSx1")
    import jax
    import torch

    med = statistics.median
    flops = iql_update_flops()
    gf = flops["total"] / 1e9
    res: dict = {"machine": {"cpu": platform.processor() or platform.machine(),
                             "cores": os.cpu_count(), "jax": jax.__version__,
                             "torch": torch.__version__, "torch_threads": torch.get_num_threads(),
                             "loadavg_before": os.getloadavg()},
                 "flops_per_update": flops}
    res["matmul_gflops"] = in_subprocess("matmul", args.repeats, args.seconds)
    rows: list[tuple[str, float, float, str]] = []  # name, median/s, median per CPU-s, unit
    for s in args.seeds:
        r = res[f"ours_{s}_seeds"] = in_subprocess(f"ours:{s}", args.repeats, args.seconds)
        rows.append((f"ours (JAX, vmapped), {s} seed{'s' * (s > 1)}", med(r["per_s"]),
                     med(r["per_cpu_s"]), "seed-steps"))
    r = res["d3rlpy"] = in_subprocess("d3rlpy", args.repeats, args.seconds)
    d3 = None
    if "missing" in r:
        print(f"d3rlpy is not installed ({r['missing']}); timing an equivalent torch eager IQL "
              "instead")
    else:
        d3 = med(r["per_s"])
        rows.append((f"d3rlpy {r['version']} IQL (torch, update only)", d3, med(r["per_cpu_s"]),
                     "steps"))
    if d3 is None or args.torch_eager:
        r = res["torch_eager"] = in_subprocess("torch", args.repeats, args.seconds)
        rows.append(("torch eager IQL (own code, not d3rlpy)", med(r["per_s"]),
                     med(r["per_cpu_s"]), "steps"))
    for layout in layouts:
        r = res[f"layout_{layout.name}"] = bench_layout(layout, args.repeats, args.seconds)
        rows.append((f"layout {layout.name} ({layout.processes} process"
                     f"{'es' * (layout.processes > 1)} x {layout.seeds} seeds x "
                     f"{layout.threads} thread{'s' * (layout.threads > 1)})",
                     r["seed_steps_per_s"], float("nan"), "seed-steps"))
    if args.learners:
        from iql.registry import LEARNERS

        order = ["iql", *(n for n in LEARNERS if n != "iql"), "iql"]
        timed_rates: dict[str, list[float]] = {}
        for name in order:
            r = in_subprocess(f"learner:{name}:2", args.repeats, args.seconds)
            timed_rates.setdefault(name, []).extend(r["per_s"])
        res["learners_2_seeds"] = timed_rates
        res["vectorised_rate_ratios"] = learner_ratios(timed_rates)
        for name, r in timed_rates.items():
            rows.append((f"learner {name} (iql.registry), 2 seeds", med(r), float("nan"),
                         "seed-steps"))
    res["loadavg_after"] = os.getloadavg()

    print(f"\nOne IQL update = {gf:.3f} GFLOP of matmuls (fwd+bwd of V, actor, twin Q "
          f"{flops['trained_nets_only'] / 1e9:.3f}; no-grad forwards of target Q and updated V "
          f"{(flops['total'] - flops['trained_nets_only']) / 1e9:.3f})")
    print(f"torch threads {torch.get_num_threads()}, cores {os.cpu_count()}, load average "
          f"before/after {res['machine']['loadavg_before'][0]:.2f}/{res['loadavg_after'][0]:.2f}"
          f", {args.repeats} windows of {args.seconds:g} s each, medians\n")
    print("| what | median per second | median per CPU-second |\n|---|---|---|")
    for name, val, cpu, unit in rows:
        print(f"| {name} | {val:.1f} {unit}/s | {cpu:.1f} {unit}/CPU-s |")
    for name, val in res["matmul_gflops"].items():
        print(f"| matmul {name} float32 | {val:.1f} GFLOP/s | |")
        print(f"| roofline at {name} ({gf:.3f} GFLOP/update) | {val / gf:.1f} seed-steps/s | |")
    if d3 is not None:
        for s in args.seeds:
            v = med(res[f"ours_{s}_seeds"]["per_s"])
            print(f"| ours {s} seed{'s' * (s > 1)} / d3rlpy | {v / d3:.2f}x | |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    if args.rates and layouts:
        chosen = store_layout({x.name: res[f"layout_{x.name}"]["seed_steps_per_s"]
                               for x in layouts}, cores)
        print(f"stored in {RATES_FILE.name} for {machine_kind()!r}: iql_threads "
              f"{chosen['iql_threads']} ({chosen['iql_layout_gains']})")
    if args.rates and args.learners:
        store_entry({"vectorised_rate_ratios": res["vectorised_rate_ratios"],
                     "vectorised_rate_ratios_measured": time.strftime("%Y-%m-%d")})
        print(f"stored in {RATES_FILE.name} for {machine_kind()!r}: vectorised_rate_ratios "
              f"{res['vectorised_rate_ratios']}")


if __name__ == "__main__":
    main()
