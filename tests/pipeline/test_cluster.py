"""A real cluster: `dask scheduler` and two `dask worker` processes on loopback, over TCP."""

import shutil
import socket
import subprocess

import pytest

from pipeline.run import run_workflow

from .test_schedulers import annotations


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster():
    distributed = pytest.importorskip("distributed")
    dask_cli = shutil.which("dask") or pytest.skip("the `dask` command is not installed")
    address = f"tcp://127.0.0.1:{free_port()}"
    port = address.rsplit(":", 1)[1]
    procs = [subprocess.Popen([dask_cli, "scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [dask_cli, "worker", address, "--nthreads", "1", "--no-dashboard", "--name", f"w{len(procs)}"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with distributed.Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_scheduler_and_two_workers_over_tcp_give_the_same_annotations(cluster, demo_run, tmp_path):
    workflow, threaded = demo_run
    summary = run_workflow(workflow, output=tmp_path / "tcp", scheduler=cluster)
    assert not summary.failed
    assert annotations(summary.run_dir)[1] == annotations(threaded.run_dir)[1]
