"""Mask R-CNN with two classes (background, dynamic) and where its weights come from."""

from __future__ import annotations

from pathlib import Path

import torch
from torchvision.models.detection import MaskRCNN, maskrcnn_resnet50_fpn
from torchvision.models.detection.backbone_utils import resnet_fpn_backbone
from torchvision.ops import misc as misc_ops

NUM_CLASSES = 2  # background (static) and dynamic


def build_model(backbone: str = "resnet50", *, weights: str | None = None, backbone_weights: str | None = None,
                min_size: int = 800, max_size: int = 1333) -> torch.nn.Module:
    """torchvision's Mask R-CNN with an FPN backbone and a 2-class head.

    Parameters
    ----------
    backbone : {'resnet50', 'resnet34', 'resnet18'}
        ResNet-50-FPN is the paper's; the smaller ones make CPU runs practical.
    weights : str, optional
        Detector weights: a local file (a state dict, or a checkpoint of ours), whose
        tensors of matching shape are loaded (the 91-class COCO head is not), or ``"coco"``
        for torchvision's COCO weights, downloaded, so only where the machine is online.
    backbone_weights : str, optional
        A local file with ResNet (ImageNet) weights for the backbone alone.
    min_size, max_size : int
        torchvision's resizing of the input images.

    Raises
    ------
    FileNotFoundError
        For a weights file that does not exist.
    """
    pretrained = bool(weights or backbone_weights)
    # A backbone without trained weights learns its batch statistics; trained ones stay frozen.
    norm = misc_ops.FrozenBatchNorm2d if pretrained else torch.nn.BatchNorm2d
    if backbone == "resnet50" and weights == "coco":
        from torchvision.models.detection import MaskRCNN_ResNet50_FPN_Weights

        model = maskrcnn_resnet50_fpn(weights=MaskRCNN_ResNet50_FPN_Weights.COCO_V1, min_size=min_size,
                                      max_size=max_size)
        _replace_heads(model)
        return model
    if weights == "coco":
        raise ValueError("torchvision's COCO weights exist for the resnet50 backbone only")
    body = resnet_fpn_backbone(backbone_name=backbone, weights=None, trainable_layers=5, norm_layer=norm)
    model = MaskRCNN(body, num_classes=NUM_CLASSES, min_size=min_size, max_size=max_size)
    if backbone_weights:
        state = _load(backbone_weights)
        missing = model.backbone.body.load_state_dict(state, strict=False)
        if len(missing.missing_keys) == len(model.backbone.body.state_dict()):
            raise ValueError(f"{backbone_weights}: no tensor fits the {backbone} backbone")
    if weights:
        load_matching(model, _load(weights))
    return model


def _replace_heads(model: MaskRCNN) -> None:
    from torchvision.models.detection.faster_rcnn import FastRCNNPredictor
    from torchvision.models.detection.mask_rcnn import MaskRCNNPredictor

    box_in = model.roi_heads.box_predictor.cls_score.in_features
    model.roi_heads.box_predictor = FastRCNNPredictor(box_in, NUM_CLASSES)
    mask_in = model.roi_heads.mask_predictor.conv5_mask.in_channels
    model.roi_heads.mask_predictor = MaskRCNNPredictor(mask_in, 256, NUM_CLASSES)


def _load(path: str) -> dict:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such weights file")
    state = torch.load(p, map_location="cpu", weights_only=True)
    return state.get("model", state) if isinstance(state, dict) else state


def load_matching(model: torch.nn.Module, state: dict) -> int:
    """Load the tensors whose names and shapes match; returns how many were loaded."""
    own = model.state_dict()
    fit = {k: v for k, v in state.items() if k in own and own[k].shape == v.shape}
    if not fit:
        raise ValueError("no tensor of the weights fits this model")
    own.update(fit)
    model.load_state_dict(own)
    return len(fit)


def freeze_backbone(model: MaskRCNN, frozen: bool = True) -> None:
    """Stage 1 trains the heads only (RPN, box and mask heads, FPN): the ResNet body is fixed."""
    for p in model.backbone.body.parameters():
        p.requires_grad = not frozen
    for m in model.backbone.body.modules():  # batch statistics stay as they are too
        if isinstance(m, torch.nn.BatchNorm2d):
            m.eval() if frozen else m.train()
