"""Where the benchmark's jobs run changes nothing in what they return (issue 14, item 4):
:func:`benchmarks.distributed.map_jobs` in this process, in local processes and on Ray, and
``python -m benchmarks.compare --ray`` / ``benchmarks.robustness --ray`` against the local runs.

The Ray tests need the ``[rllib]`` extra; ``.ci/run`` runs them in its second environment.
"""

from __future__ import annotations

import importlib.util
import json
import time
from pathlib import Path

import pytest

from benchmarks.distributed import map_jobs

HAS_RAY = importlib.util.find_spec("ray") is not None
needs_ray = pytest.mark.skipif(not HAS_RAY, reason="the [rllib] extra is not installed")


def slow_square(x: int) -> int:
    """Later jobs finish first: the results must still come in the jobs' order."""
    time.sleep(0.05 * (4 - x) if x < 4 else 0.0)
    return x * x


@pytest.mark.parametrize("workers", [1, 2])
def test_local_results_come_in_job_order(workers):
    seen = []
    assert map_jobs(slow_square, range(6), workers=workers, on_done=seen.append) == [0, 1, 4, 9, 16, 25]
    assert sorted(seen) == list(range(6))


def test_the_initializer_runs_before_the_jobs():
    calls = []
    map_jobs(calls.append, [1, 2], initializer=lambda: calls.append("init"))
    assert calls == ["init", 1, 2]


@pytest.fixture(scope="module")
def local_ray():
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield "local"
    ray.shutdown()


@pytest.mark.rllib
@pytest.mark.slow
@needs_ray
@pytest.mark.usefixtures("local_ray")
def test_ray_results_come_in_job_order():
    seen = []
    assert map_jobs(slow_square, range(6), ray_address="local", on_done=seen.append) == [0, 1, 4, 9, 16, 25]
    assert sorted(seen) == list(range(6))


@pytest.mark.rllib
@pytest.mark.slow
@needs_ray
@pytest.mark.usefixtures("local_ray")
def test_compare_on_ray_writes_the_local_results(tmp_path):
    from benchmarks import compare

    common = [
        "--policies",
        "goal",
        "adversarial",
        "--shields",
        "none",
        "predictive",
        "--scenarios",
        "paper",
        "--disturbance",
        "0",
        "0.25",
        "--episodes",
        "6",
        "--no-progress",
    ]
    compare.main([*common, "--workers", "1", "--out", str(tmp_path / "local")])
    compare.main([*common, "--ray", "--out", str(tmp_path / "ray")])
    local = (tmp_path / "local" / "results.csv").read_bytes()
    assert local == (tmp_path / "ray" / "results.csv").read_bytes()
    assert local.count(b"\n") == 9  # the header and 8 cells
    assert json.loads((tmp_path / "ray" / "results.json").read_text())["config"]["ray"] == "local"


@pytest.mark.rllib
@pytest.mark.slow
@needs_ray
@pytest.mark.usefixtures("local_ray")
def test_robustness_on_ray_gives_the_local_points(tmp_path):
    from benchmarks import robustness

    common = ["--levels", "0", "0.5", "--episodes", "3", "--no-progress"]
    local = robustness.main([*common, "--out", str(tmp_path / "local")])
    on_ray = robustness.main([*common, "--ray", "--out", str(tmp_path / "ray")])
    # As JSON: NaN (no episode reached the goal: time_to_goal) equals itself there.
    assert json.dumps([p.row() for p in on_ray]) == json.dumps([p.row() for p in local])
    files = [json.loads((tmp_path / d / "robustness.json").read_text()) for d in ("local", "ray")]
    assert json.dumps(files[0]["points"]) == json.dumps(files[1]["points"])
    assert len(files[0]["points"]) == 12  # 2 models x 3 triggers x 2 levels


@pytest.mark.rllib
@pytest.mark.slow
@needs_ray
def test_compare_on_a_ray_cluster_started_apart(tmp_path):
    """The cluster path: ``ray start --head`` in another process, then ``--ray ADDRESS`` (the
    project's directory shipped as the tasks' working directory)."""
    import shutil
    import socket
    import subprocess
    import sys

    from benchmarks import compare

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    import tempfile

    import ray

    ray.shutdown()  # not the module's local instance: the commands must connect to the cluster
    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent))
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths have a limit
    start = [ray_cli, "start", "--head", f"--port={port}", "--num-cpus=2", "--disable-usage-stats"]
    start += ["--include-dashboard=false", f"--temp-dir={temp}"]
    started = subprocess.run(start, capture_output=True, text=True, timeout=120)
    assert started.returncode == 0, started.stdout + started.stderr
    try:
        common = ["--policies", "goal", "--shields", "none", "predictive", "--scenarios", "paper"]
        common += ["--disturbance", "0.25", "--episodes", "4", "--no-progress"]
        compare.main([*common, "--workers", "1", "--out", str(tmp_path / "local")])
        compare.main([*common, "--ray", f"127.0.0.1:{port}", "--out", str(tmp_path / "cluster")])
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120)
        shutil.rmtree(temp, ignore_errors=True)
    local = (tmp_path / "local" / "results.csv").read_bytes()
    assert local == (tmp_path / "cluster" / "results.csv").read_bytes()


@pytest.mark.skipif(HAS_RAY, reason="Ray is installed here")
@pytest.mark.parametrize("command", ["compare", "robustness"])
def test_ray_without_ray_is_an_argument_error(command, tmp_path, capsys):
    import importlib

    module = importlib.import_module(f"benchmarks.{command}")
    with pytest.raises(SystemExit) as exit_info:
        module.main(["--ray", "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    assert 'argument --ray: needs Ray: pip install torch==2.13.0 -e ".[rllib]"' in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
