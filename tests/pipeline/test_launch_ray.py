"""The launcher's tasks under a local Ray instance: a task whose process is killed is retried
(and, its stage keeping a started run, resumes); one that fails is not. Needs the Ray extra
(`make setup-ray`); `make test-launch` runs it."""

import pytest

ray = pytest.importorskip("ray")

from pipeline.run import launch  # noqa: E402

# Ray starts its processes by fork from a test process in which other tests imported JAX; the
# forked children exec at once, so JAX's warning about threads does not apply.
pytestmark = pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(launch.ROOT)}})
    yield
    ray.shutdown()


def _remote(retries: int):
    return ray.remote(launch.execute).options(max_retries=retries,
                                              retry_exceptions=[launch.StageKilled])


def test_a_killed_task_is_retried_and_a_failed_one_is_not(local_ray, tmp_path):
    tries = tmp_path / "tries"
    # killed by SIGKILL on its first two tries, done on the third
    script = (f"echo x >> {tries}; [ $(wc -l < {tries}) -ge 3 ] || kill -9 $$")
    log = tmp_path / "killed.log"
    ref = _remote(3).remote("killed", ["bash", "-c", script], str(log), False)
    assert ray.get(ref) == "killed"
    assert tries.read_text().count("x") == 3
    assert log.read_text().count("--- ") == 3

    fails = tmp_path / "fails"
    ref = _remote(3).remote("fails", ["bash", "-c", f"echo x >> {fails}; exit 1"],
                            str(tmp_path / "fails.log"), False)
    with pytest.raises(ray.exceptions.RayTaskError, match="fails: exit 1"):
        ray.get(ref)
    assert fails.read_text().count("x") == 1


def test_retries_run_out(local_ray, tmp_path):
    ref = _remote(1).remote("always", ["bash", "-c", "kill -9 $$"], str(tmp_path / "a.log"),
                            False)
    with pytest.raises(ray.exceptions.RayTaskError, match="always: killed"):
        ray.get(ref)
    assert (tmp_path / "a.log").read_text().count("--- ") == 2


def test_a_task_waits_for_the_tasks_it_needs(local_ray, tmp_path):
    first = _remote(0).remote("first", ["bash", "-c", f"sleep 1; touch {tmp_path}/made"],
                              str(tmp_path / "1.log"), False)
    second = _remote(0).remote("second", ["test", "-f", str(tmp_path / "made")],
                               str(tmp_path / "2.log"), False, first)
    assert ray.get(second) == "second"
