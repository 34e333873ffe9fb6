"""The training stage on the CPU with small images: it learns, freezes, resumes and predicts."""

import json

import cv2
import numpy as np
import pytest
import torch
import yaml
from typer.testing import CliRunner

from pipeline.cli import app
from training.config import load_train_workflow
from training.data import CocoInstances, collate
from training.engine import train_one_epoch
from training.model import build_model, freeze_backbone
from training.train import run_training

from .conftest import one_image_coco

SMALL = {"backbone": "resnet18", "min_size": 128, "max_size": 192}


def test_dataset_reads_coco_targets(demo_coco):
    ds = CocoInstances(demo_coco, train=False)
    assert len(ds) == 5
    image, target = ds[0]
    assert image.shape == (3, 120, 160) and image.dtype == torch.float32
    assert target["masks"].shape[1:] == (120, 160) and target["boxes"].shape[1] == 4
    assert torch.all(target["labels"] == 1)


def test_overfits_one_image(demo_coco, tmp_path):
    # Measured with this seed: mask IoU on the training image 0.09 after 1 iteration, 0.45 after
    # 30, 0.79 after 40, 0.81 after 60 (loss 8.1 -> 0.55). The bar of 0.6 fails for a model that
    # does not learn, with 0.2 of room for CPU-kernel differences between machines.
    torch.manual_seed(0)
    ds = CocoInstances(one_image_coco(demo_coco, tmp_path / "one.json"), demo_coco.parent, train=False)
    model = build_model(**SMALL)
    opt = torch.optim.SGD(model.parameters(), lr=0.005, momentum=0.9, weight_decay=1e-4)
    loader = torch.utils.data.DataLoader(ds, batch_size=1, collate_fn=collate)
    first = train_one_epoch(model, opt, loader, "cpu")["loss"]
    for _ in range(59):
        last = train_one_epoch(model, opt, loader, "cpu")["loss"]
    assert last < 0.3 * first
    model.eval()
    image, target = ds[0]
    with torch.no_grad():
        pred = model([image])[0]
    union = (pred["masks"][pred["scores"] > 0.5, 0] > 0.5).any(0).numpy()
    gt = target["masks"].any(0).numpy().astype(bool)
    iou = (union & gt).sum() / (union | gt).sum()
    assert iou > 0.6, iou


def test_stage1_leaves_the_backbone_unchanged(demo_coco):
    torch.manual_seed(0)
    model = build_model(**SMALL)
    freeze_backbone(model, True)
    before = {k: v.clone() for k, v in model.backbone.body.state_dict().items()}
    heads = {k: v.clone() for k, v in model.roi_heads.state_dict().items()}
    opt = torch.optim.SGD([p for p in model.parameters() if p.requires_grad], lr=0.005, momentum=0.9)
    loader = torch.utils.data.DataLoader(CocoInstances(demo_coco), batch_size=2, collate_fn=collate)
    train_one_epoch(model, opt, loader, "cpu", frozen_backbone=True, max_iterations=2)
    after = model.backbone.body.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)  # weights and batch statistics
    assert any(not torch.equal(heads[k], v) for k, v in model.roi_heads.state_dict().items())


def train_yaml(folder, demo_coco, **over):
    data = {"name": "t", "output": "out", "data": {"real": [{"coco": str(demo_coco)}], "synth": [{"coco": str(demo_coco)}]},
            "model": SMALL, "stage1": {"epochs": 1, "lr": 0.002}, "stage2": {"epochs": 1, "lr": 0.001, "variants": ["real", "mix"]},
            "batch_size": 2, "max_iterations": 1, "device": "cpu"}
    for k, v in over.items():
        data[k] = {**data[k], **v} if isinstance(v, dict) else v
    path = folder / "train.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_resume_continues_the_same_run(demo_coco, tmp_path):
    (tmp_path / "a").mkdir()
    one = train_yaml(tmp_path / "a", demo_coco, stage1={"epochs": 1}, stage2={"epochs": 0})
    run_training(load_train_workflow(one))
    ck = tmp_path / "a" / "out" / "stage1" / "checkpoint.pt"
    first = torch.load(ck, weights_only=False)
    assert first["epoch"] == 1 and set(first) >= {"model", "optimizer", "scheduler", "settings", "epoch"}
    two = train_yaml(tmp_path / "a", demo_coco, stage1={"epochs": 2}, stage2={"epochs": 0})
    run_training(load_train_workflow(two))  # as if the run had been stopped after epoch 1
    second = torch.load(ck, weights_only=False)
    assert second["epoch"] == 2 and len(second["history"]) == 2
    assert second["history"][0] == first["history"][0]  # epoch 1 was not trained again


def test_cli_train_and_predict(demo_coco, tmp_path):
    path = train_yaml(tmp_path, demo_coco)
    result = CliRunner().invoke(app, ["train", str(path)])
    assert result.exit_code == 0, result.output
    assert "stage1 epoch 1/1" in result.stdout and "loss_mask" in result.stdout
    for variant in ("real", "mix"):
        assert (tmp_path / "out" / f"model_{variant}.pt").is_file()
    frames = sorted((demo_coco.parent / "images").rglob("*.jpg"))
    result = CliRunner().invoke(app, ["predict", str(tmp_path / "out" / "model_real.pt"), *map(str, frames),
                                      "-o", str(tmp_path / "pred"), "--score-threshold", "0.0", "--device", "cpu"])
    assert result.exit_code == 0, result.output
    masks = sorted((tmp_path / "pred").glob("*.png"))
    assert [m.stem for m in masks] == sorted(f.stem for f in frames)
    assert set(np.unique(cv2.imread(str(masks[0]), cv2.IMREAD_GRAYSCALE))) <= {0, 255}
    results = json.loads((tmp_path / "pred" / "results.json").read_text())
    assert all({"image_id", "score", "segmentation", "bbox"} <= set(r) for r in results)


def test_missing_weights_and_data_are_clear_errors(demo_coco, tmp_path):
    with pytest.raises(FileNotFoundError, match="no such weights file"):
        build_model("resnet18", weights=str(tmp_path / "nope.pt"))
    path = train_yaml(tmp_path, demo_coco, data={"real": [{"coco": str(tmp_path / "missing.json")}]})
    result = CliRunner().invoke(app, ["train", str(path)])
    assert result.exit_code == 2 and "data.real: no such file" in result.stderr



def test_weights_from_local_files_load_through_the_real_path(tmp_path):
    import torchvision
    from torchvision.models.detection import MaskRCNN
    from torchvision.models.detection.backbone_utils import resnet_fpn_backbone

    torch.manual_seed(1)
    coco_like = MaskRCNN(resnet_fpn_backbone(backbone_name="resnet18", weights=None), num_classes=91)
    torch.save(coco_like.state_dict(), tmp_path / "detector.pt")  # a 91-class detector, made here
    model = build_model("resnet18", weights=str(tmp_path / "detector.pt"))
    own = model.state_dict()
    assert torch.equal(own["backbone.body.layer1.0.conv1.weight"], coco_like.state_dict()["backbone.body.layer1.0.conv1.weight"])
    assert own["roi_heads.box_predictor.cls_score.weight"].shape[0] == 2  # the head is ours, not COCO's
    resnet = torchvision.models.resnet18(weights=None)
    torch.save(resnet.state_dict(), tmp_path / "resnet18.pt")  # ImageNet-style backbone weights, made here
    model = build_model("resnet18", backbone_weights=str(tmp_path / "resnet18.pt"))
    assert torch.equal(model.backbone.body.conv1.weight, resnet.conv1.weight)
