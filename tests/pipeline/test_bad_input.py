"""Bad input fails its own clip with a one-line reason; every other clip completes and is exported."""

import json
import shutil

import cv2
import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from pipeline.demo import generate_clip
from pipeline.errors import UserError
from pipeline.run import run_workflow
from pipeline.workflow import load_workflow

from .conftest import write_workflow


def write_video(path, frames):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, frames[0].shape[1::-1])
    for f in frames:
        writer.write(f)
    writer.release()


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad")
    generate_clip(root / "good", frames=24, width=128, height=96, seed=3)
    frames = [cv2.imread(str(p)) for p in sorted((root / "good" / "input").glob("*.png"))]
    write_video(root / "full.avi", frames)
    data = (root / "full.avi").read_bytes()
    (root / "truncated.avi").write_bytes(data[: len(data) // 2])
    (root / "header-only.avi").write_bytes(data[:5000])
    (root / "garbage.mp4").write_bytes(b"\x00not a video at all" * 500)
    (root / "few").mkdir()
    for i in range(4):
        cv2.imwrite(str(root / "few" / f"{i}.png"), frames[i])
    (root / "mixed").mkdir()
    for i in range(10):
        cv2.imwrite(str(root / "mixed" / f"{i}.png"), frames[i] if i != 6 else frames[i][:80])
    (root / "broken").mkdir()
    for i in range(10):
        cv2.imwrite(str(root / "broken" / f"{i}.png"), frames[i])
    (root / "broken" / "6.png").write_bytes(b"this is not a png")
    return root


REASONS = {
    "truncated": "stops decoding at frame",
    "header-only": "cannot open the video",
    "garbage": "cannot open the video",
    "few": "the TFS needs 3 queries",
    "mixed": "a clip needs one resolution",
    "broken": "6.png: not a readable image",
}


def workflow_for(tmp_path, sources, names):
    clips = [{"path": str(sources / "good")}] + [
        {"path": str(sources / (n if (sources / n).is_dir() else next(sources.glob(n + ".*")).name))} for n in names
    ]
    return write_workflow(tmp_path, {"output": "run", "clips": clips, "ofs": {"every": 2}, "tfs": {"count": 3}})


def test_each_bad_clip_fails_alone(tmp_path, sources):
    path = workflow_for(tmp_path, sources, list(REASONS))
    summary = run_workflow(load_workflow(path))
    status = {c.name: (c.status, c.error) for c in summary.clips}
    assert status["good"] == ("ok", None)
    for name, reason in REASONS.items():
        st, error = status[name]
        assert st == "failed", name
        assert reason in error and "\n" not in error, error
    manifest = json.loads((summary.run_dir / "manifest.json").read_text())
    assert {c["name"]: c["status"] for c in manifest["clips"]}["truncated"] == "failed"
    coco = json.loads((summary.run_dir / "instances.json").read_text())
    assert {i["clip"] for i in coco["images"]} == {"good"}


def test_the_full_video_is_fine(tmp_path, sources):
    path = write_workflow(tmp_path, {"output": "run", "clips": [{"path": str(sources / "full.avi")}],
                                      "ofs": {"every": 2}, "tfs": {"count": 3}})
    assert not run_workflow(load_workflow(path)).failed


def test_cli_exit_status_and_summary(tmp_path, sources):
    path = workflow_for(tmp_path, sources, ["garbage"])
    result = CliRunner().invoke(app, ["run", str(path), "--no-progress"])
    assert result.exit_code == 1
    assert "failed: clip garbage: ingest:" in result.stderr and "good" in result.stdout
    status = CliRunner().invoke(app, ["status", str(path)])
    assert "failed" in status.stdout and "cannot open the video" in status.stdout


def test_fail_fast_stops_at_the_first_failure(tmp_path, sources):
    path = workflow_for(tmp_path, sources, ["garbage"])
    summary = run_workflow(load_workflow(path), fail_fast=True, scheduler="synchronous")
    assert summary.stopped_by is not None and summary.stopped_by.clip == "garbage"


def test_source_removed_between_runs(tmp_path, sources):
    local = tmp_path / "src"
    shutil.copytree(sources / "few", local / "few")
    shutil.copytree(sources / "good", local / "good")
    for i in range(4, 12):
        cv2.imwrite(str(local / "few" / f"{i}.png"), cv2.imread(str(sources / "few" / "0.png")))
    path = write_workflow(tmp_path, {"output": "run", "clips": [{"path": str(local / "good")}, {"path": str(local / "few")}],
                                      "ofs": {"every": 2}, "tfs": {"count": 3}})
    assert not run_workflow(load_workflow(path)).failed
    shutil.rmtree(local / "few")
    summary = run_workflow(load_workflow(path))
    status = {c.name: (c.status, c.error) for c in summary.clips}
    assert status["good"] == ("ok", None)
    assert status["few"][0] == "failed" and "source removed since the last run" in status["few"][1]


def test_unwritable_output_is_a_clear_error_and_writes_no_record(tmp_path, sources):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    path = write_workflow(tmp_path, {"output": "file/run", "clips": [{"path": str(sources / "good")}]})
    with pytest.raises(UserError, match="cannot write the run directory"):
        run_workflow(load_workflow(path))
    assert blocker.read_text() == "not a folder"


def test_a_clip_name_cannot_write_outside_the_run_directory(tmp_path, sources):
    path = write_workflow(tmp_path / "w", {"output": "run", "ofs": {"every": 2}, "tfs": {"count": 3},
                                            "clips": [{"path": str(sources / "good"), "name": "../../../escape"}]})
    before = set(tmp_path.rglob("*"))
    summary = run_workflow(load_workflow(path))
    assert [c.name for c in summary.clips] == ["escape"]
    new = set(tmp_path.rglob("*")) - before
    assert new and all(p.is_relative_to(tmp_path / "w" / "run") for p in new)
