"""The same workflow on other schedulers gives the same annotations."""

import json

import pytest

from pipeline.run import run_workflow


def annotations(run_dir):
    data = json.loads((run_dir / "instances.json").read_text())
    images = [(i["id"], i["file_name"], i["width"], i["height"]) for i in data["images"]]
    anns = [(a["id"], a["image_id"], a["segmentation"]["counts"], a["bbox"], a["area"]) for a in data["annotations"]]
    return images, anns


def test_local_cluster_with_two_worker_processes(demo_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    workflow, threaded = demo_run
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        summary = run_workflow(workflow, output=tmp_path / "cluster", scheduler=cluster.scheduler_address)
    assert not summary.failed
    assert all(c.stages["done"] == 22 for c in summary.clips)  # ingest, background, 4 x 5 query stages
    a_images, a_anns = annotations(threaded.run_dir)
    b_images, b_anns = annotations(summary.run_dir)
    assert [i[2:] for i in a_images] == [i[2:] for i in b_images]
    assert [i[1].split("images/")[1] for i in a_images] == [i[1].split("images/")[1] for i in b_images]
    assert a_anns == b_anns


def test_process_scheduler(demo_run, tmp_path):
    workflow, threaded = demo_run
    summary = run_workflow(workflow, output=tmp_path / "procs", scheduler="processes", workers=2)
    assert annotations(summary.run_dir)[1] == annotations(threaded.run_dir)[1]
