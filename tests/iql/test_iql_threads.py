"""The machine's layout of seed-vectorised training: how many XLA threads a process takes
(infra.machine.vectorised_threads, `iql train --threads`), how stages and estimates use it,
and that it changes no number of a run (benchmarks/iql_speed.py chooses it); nor does
loading a compiled program from JAX's persistent cache."""

import json
import subprocess
import sys

import pytest

from infra import machine
from infra.paths import ROOT
from pipeline.grid.kinds import OFFLINE, ONLINE, threads
from pipeline.run import estimate

TRAIN = """
import hashlib, sys, numpy as np, jax, jax.numpy as jnp
from infra.machine import limit_xla_threads
limit_xla_threads(int(sys.argv[1]))
from iql import learner
from iql.config import IQLConfig
rng = np.random.default_rng(0); n = 2000
f = lambda *s: jnp.asarray(rng.normal(size=s).astype(np.float32))
data = learner.Batch(f(n, 15), jnp.tanh(f(n, 3)), f(n), jnp.ones(n, jnp.float32), f(n, 15))
setup = learner.Setup(IQLConfig(batch_size=256, hidden_dims=(128, 128)), 1000)
state, _ = learner.make_train_fn(setup)(learner.init_states(setup, [3, 4], 15, 3), data, 20)
print(hashlib.sha256(b"".join(np.asarray(x).tobytes()
                               for x in jax.tree_util.tree_leaves(state))).hexdigest())
"""


def _digest(threads: int, **env: str) -> str:
    out = subprocess.run([sys.executable, "-c", TRAIN, str(threads)], cwd=ROOT, check=True,
                         capture_output=True, text=True,
                         env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT), **env})
    return out.stdout.strip()


@pytest.mark.slow
def test_one_thread_and_every_core_train_the_same_bits():
    assert _digest(1) == _digest(0)


@pytest.mark.slow
def test_a_program_from_the_compilation_cache_trains_the_same_bits(tmp_path):
    """The Makefile points JAX's persistent compilation cache at build/jax-cache: a stage
    that loads its compiled update from there trains what a fresh compile trains."""
    cache = {"JAX_COMPILATION_CACHE_DIR": str(tmp_path),
             "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0"}
    fresh = _digest(0)
    assert _digest(0, **cache) == fresh
    assert any(tmp_path.iterdir())  # the first run filled the cache
    assert _digest(0, **cache) == fresh


def test_xla_runs_single_threaded_only_when_asked(monkeypatch):
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    machine.limit_xla_threads(0)
    assert "XLA_FLAGS" not in __import__("os").environ
    machine.limit_xla_threads(1)
    assert machine.XLA_ONE_THREAD in __import__("os").environ["XLA_FLAGS"]
    monkeypatch.setenv("XLA_FLAGS", "intra_op_parallelism_threads=2")
    machine.limit_xla_threads(1)  # a thread count the caller chose is kept
    assert __import__("os").environ["XLA_FLAGS"] == "intra_op_parallelism_threads=2"


def _rates_file(tmp_path, **entry):
    path = tmp_path / "rates.json"
    path.write_text(json.dumps({machine.machine_kind(): {"device": "cpu", **entry}}))
    return path


def test_the_layout_of_this_machine_kind_sets_the_threads(tmp_path):
    assert machine.vectorised_threads(4, tmp_path / "missing.json") == 4
    assert machine.vectorised_threads(4, _rates_file(tmp_path)) == 4
    assert machine.vectorised_threads(4, _rates_file(tmp_path, iql_threads=0)) == 4
    assert machine.vectorised_threads(4, _rates_file(tmp_path, iql_threads=1)) == 1
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"cpu | another CPU | avx2": {"iql_threads": 1}}))
    assert machine.vectorised_threads(4, other) == 4
    for bad, why in ((_rates_file(tmp_path, iql_threads=2), "1 thread or on all cores"),
                     (tmp_path / "broken.json", "not a rates file")):
        if bad.name == "broken.json":
            bad.write_text("{")
        with pytest.raises(ValueError, match=why) as error:
            machine.vectorised_threads(4, bad)
        assert str(bad) in str(error.value)


def test_a_stage_takes_its_layouts_threads():
    assert [threads(OFFLINE, 2, 2), threads(OFFLINE, 2, 2, 1), threads(OFFLINE, 2, 2, 4),
            threads(ONLINE, 3, 2, 1)] == [2, 1, 2, 2]


def test_the_estimate_runs_single_threaded_stages_side_by_side():
    one = estimate.Rates("cpu", "cpu", 100.0, 0.0, False, {"sac": 50.0}, "test", 2)
    split = estimate.Rates("cpu", "cpu", 100.0, 0.0, False, {"sac": 50.0}, "test", 2,
                           iql_threads=1, iql_process_share=0.75)
    assert split.steps_per_s(OFFLINE, "iql") == pytest.approx(75.0)
    w = estimate.Workload([100.0] * 4, [0.0] * 4, [])
    assert estimate.expected_s(w, one, cores=2) == pytest.approx(400.0)
    assert estimate.expected_s(w, split, cores=2) == pytest.approx(200.0)
    assert estimate.expected_s(estimate.Workload([100.0], [0.0], []), split, 2) == 100.0
    assert estimate.Rates.from_dict({
        "device": "cpu", "device_kind": "cpu", "iql_seed_steps_per_s": 1, "overlap": False,
        "eval_s_per_seed_episode": 0, "sb3_env_steps_per_s": {}, "iql_threads": 1,
        "iql_process_share": 0.6}).side_by_side(2) == 2


def test_train_takes_the_threads_option_in_range():
    from infra.cli import UsageError
    from iql.cli import build_parser

    base = ["train", "--dataset", "d.npz", "--seeds", "0", "--out", "o", "--steps", "10",
            "--eval-every", "5"]
    assert build_parser().parse_args(base).threads is None
    assert build_parser().parse_args([*base, "--threads", "1"]).threads == 1
    with pytest.raises(UsageError, match=r"--threads must be in \[0, 1\], got 3"):
        build_parser().parse_args([*base, "--threads", "3"])



def test_nothing_starts_jax_before_train_sets_its_threads():
    """`iql train` sets XLA_FLAGS after its imports, which JAX reads when its backend starts:
    importing what the command imports must not start it."""
    code = ("import iql.cli, iql.train, iql.data, iql.task, env.evaluation\n"
            "from jax._src import xla_bridge\n"
            "print(bool(xla_bridge._backends))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, text=True,
                         capture_output=True, env={"PATH": "/usr/bin:/bin",
                                                   "PYTHONPATH": str(ROOT)})
    assert out.stdout.strip() == "False"


def test_initial_parameters_do_not_depend_on_the_blas_thread_count():
    """The orthogonal initialisers' QR runs in LAPACK, whose last bits depend on OpenBLAS's
    thread count (the machine's cores by default); stack_seeds pins it to one."""
    import jax
    import numpy as np
    from threadpoolctl import threadpool_limits

    from iql import learner
    from iql.config import IQLConfig

    with machine.one_blas_thread():  # loads the LAPACK that jaxlib calls
        pass
    setup = learner.Setup(IQLConfig(hidden_dims=(256, 256)), 100, fast_compile=True)

    def digest(blas_threads: int) -> bytes:
        with threadpool_limits(limits=blas_threads, user_api="blas"):
            state = learner.init_states(setup, [0], 10, 5)
        return b"".join(np.asarray(x).tobytes() for x in jax.tree_util.tree_leaves(state))

    assert digest(2) == digest(1)
