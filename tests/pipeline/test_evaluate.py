"""Metrics on hand-made cases, and each ground-truth format on small fixtures."""

import json
import math

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from pipeline.errors import UserError
from pipeline.evaluate import cityscapes_label_ids, evaluate
from pipeline.export import encode_instance
from pipeline.metrics import confusion


def test_cdnet_values_shadow_is_negative_unknown_and_outside_roi_are_ignored():
    gt = np.array([[255, 255, 0, 50, 85, 170]], np.uint8)
    pred = np.array([[1, 0, 1, 1, 1, 1]], bool)
    c = confusion(pred, gt)
    assert (c.tp, c.fn, c.fp, c.tn) == (1, 1, 2, 0)
    roi = np.array([[1, 1, 0, 1, 1, 1]], bool)
    c = confusion(pred, gt, roi)
    assert (c.tp, c.fn, c.fp) == (1, 1, 1)


def test_empty_masks():
    c = confusion(np.zeros((3, 3), bool), np.zeros((3, 3), np.uint8))
    assert math.isnan(c.f1) and math.isnan(c.precision) and c.tn == 9


def write(path, img):
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)


def pred_folder(tmp_path, masks: dict):
    for name, m in masks.items():
        write(tmp_path / "pred" / "clip" / f"{name}.png", m.astype(np.uint8) * 255)
    return tmp_path / "pred"


def test_pooled_f1_and_mean_of_frame_f1_differ(tmp_path):
    big = np.zeros((10, 10), bool)
    big[:, :5] = True  # 50 px of object, all found
    small = np.zeros((10, 10), bool)
    small[0, 0] = True  # 1 px of object, missed; 1 px predicted elsewhere
    miss = np.zeros((10, 10), bool)
    miss[9, 9] = True
    preds = pred_folder(tmp_path, {"in000001": big, "in000002": miss, "in000003": np.zeros((10, 10), bool)})
    gt = tmp_path / "gt"
    write(gt / "a" / "in000001.png", big.astype(np.uint8) * 255)
    write(gt / "a" / "in000002.png", small.astype(np.uint8) * 255)
    write(gt / "a" / "in000003.png", np.zeros((10, 10), np.uint8))  # nothing there, nothing found: F1 1
    r = evaluate(preds, gt, "masks")
    o = r["overall"]
    assert (o["tp"], o["fp"], o["fn"], o["frames"]) == (50, 1, 1, 3)
    assert o["f1"] == pytest.approx(100 / 102)
    assert o["mean_frame_f1"] == pytest.approx((1 + 0 + 1) / 3)


def cdnet_fixture(root):
    gt = np.zeros((8, 8), np.uint8)
    gt[2:6, 2:6] = 255
    gt[6, 2:6] = 50
    for n in range(1, 6):
        write(root / "groundtruth" / f"gt{n:06d}.png", gt if n >= 3 else np.full((8, 8), 85, np.uint8))
    roi = np.full((8, 8), 255, np.uint8)
    roi[:, 7] = 0
    write(root / "ROI.bmp", roi)
    (root / "temporalROI.txt").write_text("3 4\n")
    return gt


def test_cdnet_format_uses_temporal_roi_and_roi(tmp_path):
    cdnet_fixture(tmp_path / "cd")
    pred = np.zeros((8, 8), bool)
    pred[2:7, 2:8] = True  # object, its shadow, and a column outside the ROI
    preds = pred_folder(tmp_path, {f"in{n:06d}": pred for n in range(1, 6)})
    r = evaluate(preds, tmp_path / "cd", "cdnet")
    assert [f["frame"] for f in r["frames"]] == ["in000003", "in000004"]
    o = r["overall"]
    assert (o["tp"], o["fp"], o["fn"]) == (32, 2 * (4 + 5), 0)  # per frame: 4 of shadow, 5 in column 6


def test_cityscapes_label_table_comes_from_cityscapesscripts():
    positive, ignored = cityscapes_label_ids()
    assert {24, 25, 26, 27, 28, 31, 32, 33, 5} <= positive  # person ... bicycle, and `dynamic`
    assert {0, 1, 2, 3, 4, 6} <= ignored and 7 not in ignored | positive  # road is a scored negative


def test_cityscapes_format_per_city(tmp_path):
    ids = np.full((4, 6), 7, np.uint8)  # road
    ids[1:3, 1:3] = 26  # car
    ids[0, 5] = 0  # unlabeled: not scored
    for city in ("aachen", "bonn"):
        write(tmp_path / "gtFine" / "val" / city / f"{city}_000000_000019_gtFine_labelIds.png", ids)
    pred = np.zeros((4, 6), bool)
    pred[1:3, 1:4] = True
    pred[0, 5] = True
    preds = pred_folder(tmp_path, {f"{c}_000000_000019_leftImg8bit": pred for c in ("aachen", "bonn")})
    r = evaluate(preds, tmp_path / "gtFine", "cityscapes")
    assert set(r["sequences"]) == {"aachen", "bonn"}
    s = r["sequences"]["bonn"]
    assert (s["tp"], s["fp"], s["fn"]) == (4, 2, 0)


def test_cityscapes_real_sample():
    sample = __import__("pathlib").Path(__file__).resolve().parents[3] / "shared/data/cityscapes-sample"
    if not sample.is_dir():
        pytest.skip("../shared is not beside this checkout")
    ids = cv2.imread(str(sample / "gtFine/frankfurt_000000_000294_gtFine_labelIds.png"), cv2.IMREAD_UNCHANGED)
    positive, _ = cityscapes_label_ids()
    assert np.isin(ids, list(positive)).any()  # the sample holds people or cars


def test_coco_format(tmp_path):
    m = np.zeros((6, 6), bool)
    m[1:4, 1:4] = True
    ann = {"id": 1, "image_id": 1, "category_id": 1, "iscrowd": 0, **encode_instance(m)}
    data = {"images": [{"id": 1, "file_name": "imgs/frame_000010.jpg", "width": 6, "height": 6}],
            "annotations": [ann], "categories": [{"id": 1, "name": "dynamic"}]}
    (tmp_path / "gt.json").write_text(json.dumps(data))
    preds = pred_folder(tmp_path, {"frame_000010": m})
    assert evaluate(preds, tmp_path / "gt.json", "coco")["overall"]["f1"] == 1.0


def test_evaluate_a_run_directory_and_write_json_and_csv(demo_run, tmp_path):
    _, summary = demo_run
    gt = summary.run_dir.parent / "data" / "demo" / "street-01"
    result = CliRunner().invoke(app, ["evaluate", str(summary.run_dir), "--gt", str(gt), "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    data = json.loads((tmp_path / "evaluation.json").read_text())
    assert list(data["clips"]) == ["street-01"] and data["overall"]["frames"] == 5
    clip = next(c for c in summary.clips if c.name == "street-01")
    assert data["overall"]["f1"] == pytest.approx(clip.metrics["f1"])  # the run's own scoring agrees
    assert (tmp_path / "evaluation_frames.csv").read_text().count("\n") == 6


def test_errors(tmp_path):
    with pytest.raises(UserError, match="no such file"):
        evaluate(tmp_path, tmp_path / "nope", "cdnet")
    with pytest.raises(UserError, match="use one of"):
        evaluate(tmp_path, tmp_path, "voc")
    write(tmp_path / "gt" / "a.png", np.zeros((2, 2), np.uint8))
    (tmp_path / "empty").mkdir()
    with pytest.raises(UserError, match="no PNG masks"):
        evaluate(tmp_path / "empty", tmp_path / "gt", "masks")
