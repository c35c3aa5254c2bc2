"""The seed layouts benchmarks/iql_speed.py times: parsed and checked at the boundary, each
process pinned to cores of its own, and one layout timed end to end (no speed asserted)."""

import importlib.util
import os
import sys

import pytest

from infra.paths import ROOT


def _module():
    spec = importlib.util.spec_from_file_location("iql_speed", ROOT / "benchmarks/iql_speed.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["iql_speed"] = module  # dataclasses resolve the module by name
    spec.loader.exec_module(module)
    return module


iql_speed = _module()


def test_layouts_are_parsed_and_refused_by_name():
    layout = iql_speed.parse_layout("2x1x1", cores=2)
    assert (layout.processes, layout.seeds, layout.threads, layout.name) == (2, 1, 1, "2x1x1")
    for bad, why in (("2x1", "PxSxT"), ("0x1x1", "PxSxT"), ("2xax1", "PxSxT"),
                     ("2x2x2", "needs 4 cores")):
        with pytest.raises(ValueError, match=why):
            iql_speed.parse_layout(bad, cores=2)


def test_each_process_gets_cores_of_its_own():
    cores = [0, 1, 2, 3]
    assert iql_speed.layout_cores(iql_speed.Layout(2, 2, 1), cores) == [[0], [1]]
    assert iql_speed.layout_cores(iql_speed.Layout(2, 1, 2), cores) == [[0, 1], [2, 3]]
    assert iql_speed.layout_cores(iql_speed.Layout(1, 10, 4), cores) == [[0, 1, 2, 3]]
    assert "intra_op_parallelism_threads=1" in iql_speed.xla_thread_flags(1)
    assert iql_speed.xla_thread_flags(2) == ""


@pytest.mark.slow
def test_a_layout_is_timed_with_one_rate_per_process():
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs two cores")
    result = iql_speed.bench_layout(iql_speed.Layout(2, 1, 1), repeats=1, seconds=0.2)
    assert len(result["per_process"]) == 2 and all(r > 0 for r in result["per_process"])
    assert result["seed_steps_per_s"] == pytest.approx(sum(result["per_process"]))
