"""The seed layouts benchmarks/iql_speed.py times: parsed and checked at the boundary, each
process pinned to cores of its own, one layout timed end to end (no speed asserted), and the
machine's layout chosen from the rates and stored."""

import importlib.util
import json
import os
import sys

import pytest

from infra import machine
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


def test_single_threaded_processes_are_chosen_only_by_the_margin():
    near = iql_speed.choose_layout({"1x2x2": 86.3, "2x2x1": 90.6, "2x1x1": 81.8}, cores=2)
    assert near["iql_threads"] == 0 and near["iql_process_share"] == 1.0
    assert near["iql_layout_gains"] == {"2x2x1 vs 1x2x2": pytest.approx(90.6 / 86.3, abs=1e-4)}
    far = iql_speed.choose_layout({"1x10x2": 400.0, "2x10x1": 600.0}, cores=2)
    assert far["iql_threads"] == 1 and far["iql_process_share"] == pytest.approx(0.75)
    mixed = {"1x2x2": 100.0, "2x2x1": 150.0, "1x10x2": 100.0, "2x10x1": 105.0}
    assert iql_speed.choose_layout(mixed, cores=2)["iql_threads"] == 0  # every pair must agree
    assert iql_speed.choose_layout({"1x2x2": 86.3, "2x1x1": 90.0}, cores=2) is None


def test_the_chosen_layout_is_stored_in_this_machines_entry(tmp_path):
    path = tmp_path / "rates.json"
    path.write_text(json.dumps({machine.machine_kind(): {"iql_seed_steps_per_s": 50.0}}))
    chosen = iql_speed.store_layout({"1x10x2": 400.0, "2x10x1": 600.0}, 2, path)
    entry = json.loads(path.read_text())[machine.machine_kind()]
    assert entry["iql_threads"] == 1 == chosen["iql_threads"]
    assert entry["iql_layouts"] == {"1x10x2": 400.0, "2x10x1": 600.0}
    assert entry["iql_seed_steps_per_s"] == 50.0  # the rest of the entry is kept
    with pytest.raises(ValueError, match="paper_slice"):
        iql_speed.store_layout({"1x10x2": 1.0, "2x10x1": 2.0}, 2, tmp_path / "none.json")
    with pytest.raises(ValueError, match="timed both"):
        iql_speed.store_layout({"1x10x2": 1.0}, 2, path)


def test_learners_are_timed_against_iql_and_stored(tmp_path):
    """Each learner's median over IQL's (both IQL windows pooled), stored beside the rest of
    this machine's entry (a slow test times one learner end to end; no speed asserted)."""
    ratios = iql_speed.learner_ratios({"iql": [10.0, 12.0, 11.0, 9.0], "bc": [50.0, 60.0]})
    assert ratios == {"bc": pytest.approx(55.0 / 10.5, abs=1e-4)}
    path = tmp_path / "rates.json"
    path.write_text(json.dumps({machine.machine_kind(): {"iql_seed_steps_per_s": 50.0}}))
    iql_speed.store_entry({"vectorised_rate_ratios": ratios}, path)
    entry = json.loads(path.read_text())[machine.machine_kind()]
    assert entry == {"iql_seed_steps_per_s": 50.0, "vectorised_rate_ratios": ratios}


@pytest.mark.slow
def test_a_learner_of_the_registry_is_timed_end_to_end():
    timed = iql_speed.in_subprocess("learner:bc:1", 1, 0.2)
    assert len(timed["per_s"]) == 1 and timed["per_s"][0] > 0
