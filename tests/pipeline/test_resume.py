"""Resume: only what changed is recomputed, a killed run finishes with identical outputs."""

import json
import signal
import subprocess
import sys
import time

import cv2
import pytest
import yaml

from pipeline.demo import generate_clip
from pipeline.errors import UserError
from pipeline.lock import RunLock
from pipeline.run import run_workflow
from pipeline.workflow import load_workflow

from .conftest import ROOT, write_workflow

QUERIES = 3
TASKS_PER_CLIP = 2 + 4 * QUERIES  # ingest, background, then 4 stages per query (default preset)


@pytest.fixture(scope="module")
def clips_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("clips")
    for k in range(3):
        generate_clip(folder / f"cam-{k}", frames=30, width=160, height=120, seed=10 + k)
    return folder


def small_workflow(tmp_path, clips_dir, **extra):
    data = {
        "output": "run",
        "clips": [{"path": str(clips_dir / "cam-*")}],
        "ofs": {"every": 2},
        "tfs": {"count": QUERIES},
        **extra,
    }
    return write_workflow(tmp_path, data)


def ran(summary, stage=None):
    """Stage tasks computed per clip in a run (from the run's own summary)."""
    return {c.name: c.stages.get("done", 0) for c in summary.clips}


def test_unchanged_workflow_does_no_stage_work(tmp_path, clips_dir):
    wf = load_workflow(small_workflow(tmp_path, clips_dir))
    first = run_workflow(wf)
    assert ran(first) == {f"cam-{k}": TASKS_PER_CLIP for k in range(3)}
    again = run_workflow(wf)
    assert ran(again) == {f"cam-{k}": 0 for k in range(3)}
    assert all(c.stages["reused"] == TASKS_PER_CLIP for c in again.clips)


def test_superpixel_change_reuses_ofs_and_votes(tmp_path, clips_dir):
    path = small_workflow(tmp_path, clips_dir)
    run_workflow(load_workflow(path))
    data = yaml.safe_load(path.read_text())
    data["superpixels"] = {"n_segments": 200}
    path.write_text(yaml.safe_dump(data))
    reasons = []
    summary = run_workflow(load_workflow(path), on_plan=reasons.extend)
    assert reasons == [f"superpixels of clip cam-{k}: superpixels.n_segments 400 -> 200" for k in range(3)]
    for c in summary.clips:
        assert c.stages["reused"] == 2 + QUERIES  # ingest, background and the votes
        assert c.stages["done"] == 3 * QUERIES  # superpixels, morphology, instances
        assert set(c.seconds) >= {"superpixels", "morphology", "instances"}


def test_source_change_recomputes_that_clip_and_a_new_clip_only_itself(tmp_path, clips_dir):
    local = tmp_path / "clips"
    for k in range(2):
        generate_clip(local / f"cam-{k}", frames=30, width=160, height=120, seed=10 + k)
    wf = load_workflow(small_workflow(tmp_path, local))
    run_workflow(wf)
    frame = local / "cam-1" / "input" / "in000005.png"
    img = cv2.imread(str(frame))
    img[:10, :10] = 0
    cv2.imwrite(str(frame), img)
    generate_clip(local / "cam-2", frames=30, width=160, height=120, seed=12)
    reasons = []
    summary = run_workflow(wf, on_plan=reasons.extend)
    assert ran(summary) == {"cam-0": 0, "cam-1": TASKS_PER_CLIP, "cam-2": TASKS_PER_CLIP}
    assert "ingest of clip cam-1: the source changed" in reasons


def test_only_runs_some_clips_and_exports_the_finished_others(tmp_path, clips_dir):
    wf = load_workflow(small_workflow(tmp_path, clips_dir))
    summary = run_workflow(wf, only=["cam-1"])
    status = {c.name: c.status for c in summary.clips}
    assert status == {"cam-0": "not run", "cam-1": "ok", "cam-2": "not run"}
    summary = run_workflow(wf, only=["cam-[02]"])
    assert ran(summary) == {"cam-0": TASKS_PER_CLIP, "cam-1": 0, "cam-2": TASKS_PER_CLIP}
    coco = json.loads((summary.run_dir / "instances.json").read_text())
    assert {i["clip"] for i in coco["images"]} == {"cam-0", "cam-1", "cam-2"}
    with pytest.raises(UserError, match="--only nope"):
        run_workflow(wf, only=["nope"])


def test_force_recomputes_everything(tmp_path, clips_dir):
    wf = load_workflow(small_workflow(tmp_path, clips_dir))
    run_workflow(wf)
    assert ran(run_workflow(wf, force=True)) == {f"cam-{k}": TASKS_PER_CLIP for k in range(3)}


def test_a_second_run_on_the_same_output_stops(tmp_path, clips_dir):
    wf = load_workflow(small_workflow(tmp_path, clips_dir))
    (tmp_path / "run").mkdir()
    with RunLock(tmp_path / "run"):  # held by this live process
        with pytest.raises(UserError, match="another `label run` is using this run directory"):
            run_workflow(wf)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    import socket

    (tmp_path / "run" / ".lock").write_text(json.dumps({"pid": int(dead.stdout), "host": socket.gethostname()}))
    assert not run_workflow(wf).failed  # a killed run's lock is taken over
    assert not (tmp_path / "run" / ".lock").exists()


def outputs(run_dir):
    coco = json.loads((run_dir / "instances.json").read_text())
    anns = [(a["image_id"], a["segmentation"]["counts"], a["bbox"]) for a in coco["annotations"]]
    images = [i["file_name"] for i in coco["images"]]
    files = {}
    for sub in ("images", "masks"):
        for p in sorted((run_dir / sub).rglob("*")):
            if p.is_file():
                files[str(p.relative_to(run_dir))] = p.read_bytes()
    return anns, images, files


def test_kill_minus_nine_then_rerun_gives_identical_outputs(tmp_path, clips_dir):
    killed_dir = tmp_path / "killed"
    path = small_workflow(killed_dir, clips_dir)
    cmd = [sys.executable, "-m", "pipeline.cli", "run", str(path), "--no-progress", "--scheduler", "synchronous"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    records = killed_dir / "run" / "records"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        # kill once a third of the stage results are recorded: part way, detected, not timed
        if records.is_dir() and len(list(records.rglob("*-q*.json"))) >= QUERIES * 4:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.005)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in records.rglob("*.json")}
    assert 0 < len(before) < 3 * TASKS_PER_CLIP

    summary = run_workflow(load_workflow(path))
    assert not summary.failed
    assert sum(c.stages["done"] for c in summary.clips) == 3 * TASKS_PER_CLIP - len(before)
    for p, (content, mtime) in before.items():  # finished work was not repeated
        assert p.read_bytes() == content and p.stat().st_mtime_ns == mtime

    clean = run_workflow(load_workflow(small_workflow(tmp_path / "clean", clips_dir)))
    a, b = outputs(summary.run_dir), outputs(clean.run_dir)
    assert a[0] == b[0] and a[1] == b[1]
    assert a[2].keys() == b[2].keys() and all(a[2][k] == b[2][k] for k in a[2])


def test_a_full_disk_fails_the_stage_without_a_record_and_a_rerun_finishes(tmp_path, clips_dir, monkeypatch):
    import errno

    from pipeline import store

    wf = load_workflow(small_workflow(tmp_path, clips_dir))
    real = store.write_query

    def full(group, name, q, value):
        if name == "superpixel_mask" and str(group.store).endswith("cam-1"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(group, name, q, value)

    monkeypatch.setattr(store, "write_query", full)
    summary = run_workflow(wf, scheduler="synchronous")
    status = {c.name: (c.status, c.error) for c in summary.clips}
    assert status["cam-0"] == ("ok", None) and status["cam-2"] == ("ok", None)
    assert status["cam-1"][0] == "failed" and "No space left on device" in status["cam-1"][1]
    records = tmp_path / "run" / "records" / "cam-1"
    assert not list(records.glob("superpixels-q*[0-9].json"))  # nothing claims the missing masks
    assert list(records.glob("superpixels-q*.failed.json"))
    monkeypatch.setattr(store, "write_query", real)
    again = run_workflow(wf)
    assert not again.failed
    assert ran(again) == {"cam-0": 0, "cam-1": 3 * QUERIES, "cam-2": 0}  # superpixels onwards, for cam-1 only
