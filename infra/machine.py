"""A description of the machine and library versions a run used, for its provenance."""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path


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
