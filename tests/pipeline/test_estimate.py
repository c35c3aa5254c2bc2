"""Expected durations from measured rates (pipeline.run.estimate)."""

import json

import pytest

from pipeline.grid.experiments import budget, load_grid
from pipeline.grid.profiles import load_profile
from pipeline.run import estimate


def _rates(device="cpu", seed_steps=100.0, overlap=False) -> estimate.Rates:
    return estimate.Rates(device, device, seed_steps, 0.01, overlap,
                          {"sac": 50.0, "ddpg": 50.0}, "test", 2)


def test_the_paper_workload_follows_the_grid():
    w = estimate.workload("paper", _rates(), _rates())
    profile = load_profile("paper")
    grid = load_grid().for_profile(profile)
    offline = [g for g in grid.groups if g.kind == "offline"]
    assert len(w.iql_train_s) == sum(budget(profile, g.budget).datasets for g in offline)
    assert w.iql_train_s[0] == pytest.approx(10 * 1_000_000 / 100.0)
    assert w.iql_eval_s[0] == pytest.approx(101 * 10 * 10 * 0.01)  # evaluations 0, 10k..1M
    online = [g for g in grid.groups if g.kind == "online"]
    assert len(w.sb3_seed_s) == sum(len(budget(profile, g.budget).seed_list) for g in online)
    assert w.sb3_seed_s[0] == pytest.approx(100_000 / 50.0)


def test_a_group_on_sbx_is_timed_at_its_library_rate_or_says_it_is_not():
    grid = load_grid().for_profile(load_profile("libraries"))
    libraries = {g.name: estimate.library(dict(g.hyperparameters)) for g in grid.groups
                 if g.learner_kind.learns_online}
    assert libraries == {"sac_dex_authors": "sbx", "sac_dex_sb3_authors": "sb3"}
    measured = estimate.Rates("cpu", "cpu", 100.0, 0.01, False, {"sac": 25.0}, "test", 2,
                              {"sac": 50.0})
    w = estimate.workload("libraries", measured, measured)
    steps = budget(load_profile("libraries"), grid.group("sac_dex_authors").budget).steps
    assert sorted(w.sb3_seed_s) == [steps / 50.0] * 5 + [steps / 25.0] * 5
    assert w.unmeasured == ()
    w = estimate.workload("libraries", _rates(), _rates())
    assert w.unmeasured == ("sac on sbx, at SB3's rate",)
    assert set(w.sb3_seed_s) == {steps / 50.0}
    lines = estimate.report("libraries", {"cpu": _rates()}, 2, 0)
    assert "another learner's rate: sac on sbx, at SB3's rate" in lines[1]
    # an offline learner other than IQL is timed at IQL's rate, and the estimate says so
    paper = estimate.workload("paper", _rates(), _rates())
    assert {"bc, at IQL's rate", "td3bc, at IQL's rate"} <= set(paper.unmeasured)


def test_resources_divide_the_work():
    w = estimate.Workload([100.0, 100.0, 100.0, 100.0], [10.0] * 4, [50.0] * 8)
    cpu = _rates()
    assert estimate.expected_s(w, cpu, cores=2) == pytest.approx(440 + 200)
    gpu = _rates("gpu", overlap=True)
    assert estimate.expected_s(w, gpu, cores=9, gpus=1) == pytest.approx(400)
    assert estimate.expected_s(w, gpu, cores=9, gpus=4) == pytest.approx(100)
    assert estimate.expected_s(w, gpu, cores=2, gpus=4) == pytest.approx(400)  # SB3 on 1 core
    assert estimate.sb3_wall_s(estimate.Workload([], [], [50.0, 10.0]), 8) == 50.0


def test_report_says_what_is_not_measured(tmp_path, monkeypatch):
    assert "no measured rates" in estimate.report("paper", {}, 2, 0)[0]
    lines = estimate.report("paper", {"cpu": _rates()}, 2, 1)
    assert "on 2 CPU cores: about" in lines[0] and "not yet measured" in lines[-1]
    path = tmp_path / "rates.json"
    path.write_text(json.dumps({"gpu": {
        "device": "gpu", "device_kind": "H100", "iql_seed_steps_per_s": 5000,
        "eval_s_per_seed_episode": 0.01, "overlap": True,
        "sb3_env_steps_per_s": {"sac": 50, "ddpg": 50}}}))
    rates = estimate.load_rates(path)
    lines = estimate.report("paper", {"cpu": _rates(), **rates}, 16, 1)
    assert "1 GPU(s) (H100)" in lines[-1]


def test_rates_of_this_machine_kind_come_before_the_devices(tmp_path):
    from infra.machine import machine_kind

    entry = {"device": "cpu", "device_kind": "cpu", "iql_seed_steps_per_s": 10.0,
             "eval_s_per_seed_episode": 0.01, "overlap": False,
             "sb3_env_steps_per_s": {"sac": 1.0, "ddpg": 1.0}}
    path = tmp_path / "rates.json"
    other = "cpu | another CPU | avx512"
    path.write_text(json.dumps({"cpu": entry, other: {**entry, "iql_seed_steps_per_s": 99.0}}))
    assert estimate.load_rates(path)["cpu"].iql_seed_steps_per_s == 10.0  # not another kind's
    path.write_text(json.dumps({"cpu": entry, machine_kind("cpu"): {
        **entry, "iql_seed_steps_per_s": 43.0}}))
    assert estimate.load_rates(path)["cpu"].iql_seed_steps_per_s == 43.0


@pytest.mark.slow
def test_the_paper_slice_benchmark_runs_at_tiny_size(tmp_path):
    """make bench-scale's script, on the tiny profile's data, without storing its rates."""
    import subprocess
    import sys

    from infra.paths import ROOT

    done = subprocess.run(
        [sys.executable, "benchmarks/paper_slice.py", "--profile", "tiny", "--group", "otr10",
         "--seeds", "0", "--steps", "20", "--eval-every", "10", "--sb3-steps", "0",
         "--no-store"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "seed-steps/s over 1 seeds" in done.stdout


def test_the_estimate_is_compared_with_runs_of_this_cpu_model_only(tmp_path):
    from infra.machine import cpu_model

    runs = tmp_path / "results/libraries/runs/sac_dex_authors/sac/seeds-200/sac"
    runs.mkdir(parents=True)
    records = [{"seed": 200, "step": k} for k in (0, 5_000, 10_000)]
    (runs / "seed200.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))

    def provenance(cpu, wall):
        (runs / "seed200.provenance.json").write_text(json.dumps(
            {"machine": {"cpu": cpu}, "time": {"wall_s": wall}}))

    rates = estimate.Rates("cpu", "cpu", 100.0, 0.01, False, {"sac": 25.0}, "test", 2,
                           {"sac": 50.0})
    provenance("another CPU", 200.0)
    assert estimate.against_runs("libraries", rates, tmp_path) == []
    provenance(cpu_model(), 300.0)  # 0.03 s a step measured, 1 / 50 = 0.02 expected
    (row,) = estimate.against_runs("libraries", rates, tmp_path)
    assert row["group"] == "sac_dex_authors" and row["ratio"] == pytest.approx(2 / 3)
    assert "ratio 0.67: outside" in estimate.against_runs_report("libraries", [row])[1]
    provenance(cpu_model(), 220.0)
    (row,) = estimate.against_runs("libraries", rates, tmp_path)
    assert "within" in estimate.against_runs_report("libraries", [row])[1]


def test_a_measured_ratio_times_another_offline_learner():
    """benchmarks/iql_speed.py --learners stores each learner's rate over IQL's; with it BC
    is timed at that multiple of IQL's rate and no longer listed as timed at IQL's."""
    from pipeline.grid.kinds import OFFLINE

    rates = estimate.Rates("cpu", "cpu", 100.0, 0.01, False, {"sac": 50.0, "ddpg": 50.0},
                           "test", 2, vectorised_rate_ratios={"bc": 5.0})
    assert rates.steps_per_s(OFFLINE, "bc") == pytest.approx(500.0)
    assert rates.steps_per_s(OFFLINE, "iql") == pytest.approx(100.0)
    assert rates.stand_in(OFFLINE, "bc") is None
    assert rates.stand_in(OFFLINE, "td3bc") == "td3bc, at IQL's rate"
    entry = {"device": "cpu", "device_kind": "cpu", "iql_seed_steps_per_s": 100.0,
             "eval_s_per_seed_episode": 0.01, "overlap": False, "sb3_env_steps_per_s": {},
             "vectorised_rate_ratios": {"bc": 5.0}}
    assert estimate.Rates.from_dict(entry).vectorised_rate_ratios == {"bc": 5.0}
    paper = estimate.workload("paper", rates, rates)
    assert "bc, at IQL's rate" not in paper.unmeasured
