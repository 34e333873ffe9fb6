"""`label import carla`: CARLA renderings with raw semantic segmentation to COCO instances."""

import cv2
import numpy as np
import pytest


def test_import_carla_union_is_the_dynamic_tags_minus_the_excluded_region(tmp_path):
    from pipeline.carla import import_carla

    rgb, seg = tmp_path / "CameraRGB", tmp_path / "CameraSeg"
    rgb.mkdir()
    seg.mkdir()
    tags = np.zeros((60, 80), np.uint8)
    tags[5:15, 5:20] = 4  # a pedestrian
    tags[20:30, 40:70] = 10  # a vehicle
    tags[50:, :] = 10  # the ego car's hood, tagged vehicle too
    tags[35:40, 0:80] = 7  # road
    cv2.imwrite(str(seg / "0.png"), np.dstack([np.zeros_like(tags), np.zeros_like(tags), tags]))  # BGR: tag in red
    cv2.imwrite(str(rgb / "0.png"), np.full((60, 80, 3), 120, np.uint8))
    data = import_carla(rgb, seg, tmp_path / "carla.json", exclude_bottom=10, min_area=0)
    from pycocotools.coco import COCO

    coco = COCO(str(tmp_path / "carla.json"))
    union = np.zeros((60, 80), bool)
    for ann in coco.loadAnns(coco.getAnnIds()):
        union |= coco.annToMask(ann).astype(bool)
    expected = np.isin(tags, [4, 10])
    expected[50:] = False
    assert np.array_equal(union, expected) and len(data["annotations"]) == 2
    assert (tmp_path / data["images"][0]["file_name"]).is_file()


def test_import_carla_on_the_real_sample(tmp_path):
    from pathlib import Path

    from pipeline.carla import import_carla

    sample = Path(__file__).resolve().parents[3] / "shared/data/carla-sample/train"
    if not sample.is_dir():
        pytest.skip("../shared is not beside this checkout")
    data = import_carla(sample / "CameraRGB", sample / "CameraSeg", tmp_path / "c.json", exclude_bottom=100,
                        min_area=0)
    from pycocotools.coco import COCO

    coco = COCO(str(tmp_path / "c.json"))
    for img in coco.loadImgs(coco.getImgIds()):
        seg = cv2.imread(str(sample / "CameraSeg" / Path(img["file_name"]).name), cv2.IMREAD_COLOR)[..., 2]
        expected = np.isin(seg, [4, 10])
        expected[-100:] = False
        union = np.zeros(expected.shape, bool)
        for ann in coco.loadAnns(coco.getAnnIds(imgIds=img["id"])):
            union |= coco.annToMask(ann).astype(bool)
        assert np.array_equal(union, expected)
    assert len(data["images"]) == 3
