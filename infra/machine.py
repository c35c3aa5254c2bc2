"""A description of the machine and library versions a run used, for its provenance."""

from __future__ import annotations

import json
import os
import platform
import sys
from collections.abc import Sequence
from contextlib import AbstractContextManager
from importlib import metadata
from pathlib import Path

RATES_FILE = Path(__file__).resolve().parents[1] / "benchmarks" / "rates.json"
XLA_ONE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def cpu_model() -> str:
    """The CPU's model name as the OS reports it."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def instruction_set() -> str:
    """The widest vector instruction set the CPU reports: avx512, avx2 or baseline (the
    machines of this project differ up to 2x in speed by it)."""
    cpuinfo = Path("/proc/cpuinfo")
    flags: set[str] = set()
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
                break
    return "avx512" if "avx512f" in flags else "avx2" if "avx2" in flags else "baseline"


def machine_kind(device: str = "cpu", device_kind: str = "") -> str:
    """The key of this machine's measured rates (benchmarks/rates.json): the device, and for a
    CPU its model and instruction set, for a GPU its kind."""
    if device == "cpu":
        return f"cpu | {cpu_model()} | {instruction_set()}"
    return f"{device} | {device_kind}"


def xla_thread_flags(threads: int) -> str:
    """XLA_FLAGS for a process on `threads` threads: single-threaded XLA for one, else XLA's
    default (every core the process may run on)."""
    return XLA_ONE_THREAD if threads == 1 else ""


def limit_xla_threads(threads: int) -> None:
    """Run this process's XLA maths on the CPU single-threaded where `threads` is 1 (through
    XLA_FLAGS, which JAX reads when it first computes; flags already naming a thread count
    are kept)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if threads == 1 and "intra_op_parallelism_threads" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {XLA_ONE_THREAD}".strip()


def one_blas_thread() -> AbstractContextManager:
    """Run LAPACK and BLAS on one thread inside the block (threadpoolctl). The last bits of
    a QR decomposition (the orthogonal initialisers') depend on OpenBLAS's thread count,
    which defaults to the machine's cores, and on a busy machine a threaded 256x256 QR takes
    about a second instead of milliseconds. scipy.linalg is imported first: it loads the
    LAPACK that jaxlib calls, which the limit only reaches once it is loaded."""
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def vectorised_threads(cores: int, path: Path = RATES_FILE) -> int:
    """Threads one seed-vectorised (XLA) training process takes on this machine: 1 where
    the layout measured for this machine's kind (`iql_threads` of its entry in
    benchmarks/rates.json, written by benchmarks/iql_speed.py --rates) runs single-threaded
    processes side by side, else all `cores`. ValueError naming the file if it is malformed."""
    if not path.is_file():
        return cores
    try:
        entry = json.loads(path.read_text()).get(machine_kind(), {})
        threads = int(entry.get("iql_threads", 0))
    except (ValueError, TypeError, AttributeError) as exc:
        raise ValueError(f"{path}: not a rates file ({exc})") from None
    if threads not in (0, 1) and threads < cores:
        raise ValueError(f"{path}: iql_threads of {machine_kind()!r} is {threads}; a "
                         "vectorised process runs on 1 thread or on all cores")
    return 1 if threads == 1 else cores


def package_versions(names: Sequence[str]) -> dict[str, str]:
    """Installed versions of the named distributions ("absent" for those not installed)."""
    versions = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "absent"
    return versions


def machine_info(packages: Sequence[str] = ("numpy",), **extra: object) -> dict[str, object]:
    """CPU, core count, Python and the versions of `packages`, plus `extra` fields."""
    return {
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        **package_versions(packages),
        **extra,
    }
