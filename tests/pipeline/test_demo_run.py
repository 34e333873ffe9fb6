"""The demo workflow end to end: zarr store, COCO JSON, masks and quality."""

import json

import cv2
import numpy as np
import zarr
from pycocotools.coco import COCO

from pipeline.demo import generate_clip


def test_every_clip_ok(demo_run):
    _, summary = demo_run
    assert [c.status for c in summary.clips] == ["ok"] * 3
    assert all(c.n_ofs == 30 and c.queries == 5 for c in summary.clips)


def test_coco_loads_and_matches_the_store(demo_run):
    _, summary = demo_run
    run_dir = summary.run_dir
    coco = COCO(str(run_dir / "instances.json"))
    assert len(coco.getImgIds()) == 15  # frames without objects are listed too
    assert coco.loadCats(1)[0]["name"] == "dynamic"
    root = zarr.open_group(run_dir / "store.zarr", mode="r")
    n_ann = 0
    for img in coco.loadImgs(coco.getImgIds()):
        assert (run_dir / img["file_name"]).is_file()
        group = root["clips"][img["clip"]]
        q = group.attrs["query_names"].index(img["frame_name"])
        labels = group["instances"][q]
        anns = coco.loadAnns(coco.getAnnIds(imgIds=img["id"]))
        assert len(anns) == labels.max()
        union = np.zeros(labels.shape, bool)
        for k, ann in enumerate(anns, start=1):
            m = coco.annToMask(ann).astype(bool)
            assert np.array_equal(m, labels == k)
            assert ann["area"] == m.sum() and ann["iscrowd"] == 0
            x, y, w, h = ann["bbox"]
            ys, xs = np.nonzero(m)
            assert (x, y, w, h) == (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
            assert isinstance(ann["segmentation"]["counts"], str)
            union |= m
        png = cv2.imread(str(run_dir / "masks" / img["clip"] / f"{img['frame_name']}.png"), cv2.IMREAD_UNCHANGED)
        assert set(np.unique(png)) <= {0, 255}
        assert np.array_equal(png == 255, union)
        n_ann += len(anns)
    assert n_ann > 0
    ids = coco.getAnnIds()
    assert sorted(ids) == list(range(1, len(ids) + 1))


def test_store_layout_and_attributes(demo_run):
    _, summary = demo_run
    group = zarr.open_group(summary.run_dir / "store.zarr", mode="r")["clips"]["street-01"]
    assert group["ofs"].shape == (30, 240, 320, 3) and group["ofs"].chunks == (1, 240, 320, 3)
    for name in ("vote", "voted", "superpixels", "superpixel_mask", "mask", "instances"):
        assert group[name].shape == (5, 240, 320) and group[name].chunks == (1, 240, 320)
    attrs = group.attrs
    assert attrs["ofs_source_indices"] == list(range(0, 90, 3))
    assert attrs["query_names"] == [f"in{attrs['ofs_source_indices'][i] + 1:06d}" for i in attrs["tfs"]]
    assert attrs["settings"]["voting"]["tau_c"] == 0.65
    assert group["noise"].shape == (240, 320, 3) and group["background"].shape == (240, 320, 3)
    assert attrs["source"]["kind"] == "images"


def test_info_records_the_workflow_and_parameters(demo_run):
    _, summary = demo_run
    info = json.loads((summary.run_dir / "instances.json").read_text())["info"]
    assert info["workflow"]["name"] == "demo" and info["workflow"]["preset"] == "default"
    assert info["parameters"]["threshold"]["method"] == "noise"


def test_mask_quality_against_the_generated_ground_truth(demo_run):
    # Measured on these clips: the default preset F1 0.99 (precision 1.00, recall 0.98); the
    # paper preset 0.91, and the paper's voted mask alone, before its superpixel step, 0.79.
    # The bar of 0.95 fails if the default falls back to the paper's quality, and leaves 0.04
    # for SLIC, OpenCV and PNG-codec differences between platforms.
    _, summary = demo_run
    m = summary.metrics
    assert m["f1"] > 0.95 and m["precision"] > 0.95 and m["recall"] > 0.93


def test_generator_is_deterministic(tmp_path):
    generate_clip(tmp_path / "a", frames=12, width=96, height=64, seed=5)
    generate_clip(tmp_path / "b", frames=12, width=96, height=64, seed=5)
    for sub in ("input/in000007.png", "groundtruth/gt000012.png"):
        assert (tmp_path / "a" / sub).read_bytes() == (tmp_path / "b" / sub).read_bytes()
    gt = cv2.imread(str(tmp_path / "a" / "groundtruth" / "gt000001.png"), cv2.IMREAD_GRAYSCALE)
    assert set(np.unique(gt)) <= {0, 255} and (gt == 255).any()
