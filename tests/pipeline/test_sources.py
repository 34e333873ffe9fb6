"""Video files and image folders as sources, frame ranges and segmenting."""

import cv2
import numpy as np
import pytest
import zarr

from pipeline.demo import generate_clip
from pipeline.errors import ClipError
from pipeline.run import run_workflow
from pipeline.sources import Clip, expand_clips, iter_ofs, safe_name
from pipeline.workflow import load_workflow

from .conftest import write_workflow


@pytest.fixture(scope="module")
def clip_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("src") / "cam"
    generate_clip(folder, frames=40, width=160, height=120, seed=1)
    return folder


@pytest.fixture(scope="module")
def video(clip_folder):
    path = clip_folder.parent / "cam.avi"
    files = sorted((clip_folder / "input").glob("*.png"))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, (160, 120))
    assert writer.isOpened()
    for f in files:
        writer.write(cv2.imread(str(f)))
    writer.release()
    return path


def test_image_folder_in_natural_order(tmp_path):
    for i in (10, 2, 1):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), np.full((8, 8, 3), i, np.uint8))
    (tmp_path / "notes.txt").write_text("not a frame")
    frames = list(iter_ofs(Clip("c", "images", tmp_path), step=1))
    assert [f.name for f in frames] == ["f1", "f2", "f10"]
    assert [int(f.rgb[0, 0, 0]) for f in frames] == [1, 2, 10]


def test_video_frames_are_named_after_their_index_and_stepped(video):
    frames = list(iter_ofs(Clip("v", "video", video, start=5, stop=20), step=4))
    assert [f.source_index for f in frames] == [5, 9, 13, 17]
    assert [f.name for f in frames] == ["frame_000005", "frame_000009", "frame_000013", "frame_000017"]
    assert frames[0].rgb.shape == (120, 160, 3)


def test_video_and_folder_give_the_same_frames(video, clip_folder):
    v = list(iter_ofs(Clip("v", "video", video, start=3, stop=9), step=3))
    f = list(iter_ofs(Clip("f", "images", clip_folder / "input", start=3, stop=9), step=3))
    assert [x.source_index for x in v] == [x.source_index for x in f] == [3, 6]
    for a, b in zip(v, f):  # MJPG is lossy
        assert np.abs(a.rgb.astype(int) - b.rgb.astype(int)).mean() < 6


def test_mixed_resolutions_are_a_clip_error(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((8, 8, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "b.png"), np.zeros((8, 9, 3), np.uint8))
    with pytest.raises(ClipError, match="b.png.*one resolution"):
        list(iter_ofs(Clip("c", "images", tmp_path), step=1))


def test_safe_names():
    assert safe_name("../../etc/passwd") == "etc-passwd"
    assert safe_name("Bahnhof 03 (left)") == "Bahnhof-03-left"
    assert safe_name("...") == "clip"


def test_segments_range_and_resize_end_to_end(video, clip_folder, tmp_path):
    path = write_workflow(
        tmp_path,
        {
            "output": "out",
            "clips": [
                {"path": str(video), "name": "road", "start": 2, "stop": 38, "segment": 18},
                {"path": str(clip_folder), "start": 10},
            ],
            "ofs": {"every": 2},
            "tfs": {"count": 3},
            "resize": {"width": 80},
        },
    )
    workflow = load_workflow(path)
    clips = expand_clips(workflow)
    assert [(c.name, c.start, c.stop) for c in clips] == [("road-seg000", 2, 20), ("road-seg001", 20, 38), ("cam", 10, None)]
    assert clips[2].ground_truth == clip_folder / "groundtruth"
    summary = run_workflow(workflow)
    assert not summary.failed
    root = zarr.open_group(summary.run_dir / "store.zarr", mode="r")["clips"]
    assert root["road-seg001"].attrs["ofs_source_indices"] == list(range(20, 38, 2))
    assert root["road-seg001"]["ofs"].shape == (9, 60, 80, 3)
    assert root["cam"].attrs["ofs_source_indices"] == list(range(10, 40, 2))
    names = root["road-seg000"].attrs["query_names"]
    assert all(n.startswith("frame_0000") for n in names)
    assert (summary.run_dir / "masks" / "road-seg000" / f"{names[0]}.png").is_file()
    cam = next(c for c in summary.clips if c.name == "cam")
    assert cam.metrics is not None and cam.metrics["frames"] == 3  # GT resized to the resized frames


def test_fingerprint_reuses_the_hash_of_unchanged_files(tmp_path):
    import json
    import os

    from pipeline.sources import fingerprint

    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(3):
        cv2.imwrite(str(folder / f"{i}.png"), np.full((4, 4, 3), i, np.uint8))
    clip = Clip("c", "images", folder)
    cache = tmp_path / "cache" / "c.json"
    first = fingerprint(clip, cache)
    assert first == fingerprint(clip) and first["files"] == 3
    data = json.loads(cache.read_text())
    data["fingerprint"]["blake2b"] = "from-the-cache"
    cache.write_text(json.dumps(data))
    assert fingerprint(clip, cache)["blake2b"] == "from-the-cache"  # not read again
    cv2.imwrite(str(folder / "1.png"), np.full((4, 4, 3), 99, np.uint8))
    st = (folder / "1.png").stat()
    os.utime(folder / "1.png", ns=(st.st_atime_ns, st.st_mtime_ns + 1000))
    changed = fingerprint(clip, cache)
    assert changed["blake2b"] not in ("from-the-cache", first["blake2b"])
