"""COCO export options: polygons, the train/val split by clip."""

import json

import numpy as np
from pycocotools import mask as mask_utils

from pipeline.export import encode_instance, polygons, split_clips
from pipeline.run import run_workflow
from pipeline.workflow import load_workflow

from .conftest import demo_workflow_data, write_workflow


def test_encode_instance_uses_pycocotools_values():
    m = np.zeros((10, 12), bool)
    m[2:5, 3:9] = True
    enc = encode_instance(m)
    assert enc["area"] == 18 and enc["bbox"] == [3.0, 2.0, 6.0, 3.0]
    rle = dict(enc["segmentation"], counts=enc["segmentation"]["counts"].encode())
    assert np.array_equal(mask_utils.decode(rle).astype(bool), m)


def test_polygons_trace_the_outer_contour():
    m = np.zeros((10, 10), bool)
    m[2:6, 2:7] = True
    (poly,) = polygons(m)
    xs, ys = poly[0::2], poly[1::2]
    assert (min(xs), max(xs), min(ys), max(ys)) == (2, 6, 2, 5)


def test_split_puts_every_clip_in_one_part():
    clips = [f"c{i}" for i in range(10)]
    train, val = split_clips(clips, 0.2, seed=1)
    assert len(val) == 2 and sorted(train + val) == sorted(clips)
    assert split_clips(clips, 0.2, seed=1) == (train, val)
    assert split_clips(["only"], 0.5, 0) == (["only"], [])


def test_split_and_polygons_end_to_end(demo_run, tmp_path):
    data = demo_workflow_data(str(demo_run[0].resolve("data/demo")))
    data["export"] = {"polygons": True, "split": {"val_fraction": 0.34, "seed": 0}, "category": "moving"}
    summary = run_workflow(load_workflow(write_workflow(tmp_path, data)))
    files = {p.name: json.loads(p.read_text()) for p in summary.exported}
    assert set(files) == {"instances.json", "instances_train.json", "instances_val.json"}
    train_clips = {i["clip"] for i in files["instances_train.json"]["images"]}
    val_clips = {i["clip"] for i in files["instances_val.json"]["images"]}
    assert len(val_clips) == 1 and not train_clips & val_clips and len(train_clips) == 2
    assert files["instances.json"]["categories"] == [{"id": 1, "name": "moving", "supercategory": "moving"}]
    ann = files["instances.json"]["annotations"][0]
    assert isinstance(ann["segmentation"], list) and len(ann["segmentation"][0]) >= 6
