"""``label predict``: per frame a binary mask PNG (for SLAM front ends) and COCO results with scores."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from pipeline.export import encode_instance
from pipeline.records import atomic_write_json
from pipeline.sources import IMAGE_SUFFIXES, VIDEO_SUFFIXES, image_files

from .model import build_model
from .train import pick_device


def load_model(path: str | Path, device) -> torch.nn.Module:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such model file")
    state = torch.load(p, map_location="cpu", weights_only=False)
    settings = state.get("model_settings") or state.get("settings", {}).get("model", {})
    model = build_model(settings.get("backbone", "resnet50"), min_size=settings.get("min_size", 800),
                        max_size=settings.get("max_size", 1333))
    model.load_state_dict(state["model"])
    return model.to(device).eval()


def iter_frames(inputs: list[Path]):
    """(name, RGB frame) of image files, folders of images and videos, in order."""
    for path in inputs:
        path = Path(path)
        if path.is_dir():
            for f in image_files(path):
                yield f.stem, cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB)
        elif path.suffix.lower() in VIDEO_SUFFIXES:
            cap = cv2.VideoCapture(str(path))
            i = 0
            while True:
                ok, bgr = cap.read()
                if not ok:
                    break
                yield f"{path.stem}_frame_{i:06d}", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
                i += 1
            cap.release()
        elif path.suffix.lower() in IMAGE_SUFFIXES:
            bgr = cv2.imread(str(path))
            if bgr is None:
                raise FileNotFoundError(f"{path}: not a readable image")
            yield path.stem, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        else:
            raise FileNotFoundError(f"{path}: neither an image, a folder of images nor a video")


@torch.no_grad()
def predict(model_path, inputs: list[Path], out: Path, *, score_threshold: float = 0.5,
            mask_threshold: float = 0.5, device: str = "auto") -> int:
    """Write ``out/<frame>.png`` (0/255, the union of instances above the score threshold) and
    ``out/results.json`` (COCO results: image_id, category_id 1, segmentation RLE, bbox, score)."""
    dev = pick_device(device)
    model = load_model(model_path, dev)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results, images = [], []
    for k, (name, rgb) in enumerate(iter_frames(inputs), start=1):
        tensor = torch.from_numpy(rgb).permute(2, 0, 1).float().div(255).to(dev)
        pred = model([tensor])[0]
        union = np.zeros(rgb.shape[:2], bool)
        for score, mask in zip(pred["scores"].cpu().numpy(), pred["masks"].cpu().numpy()):
            if score < score_threshold:
                continue
            binary = mask[0] >= mask_threshold
            if not binary.any():
                continue
            union |= binary
            results.append({"image_id": k, "category_id": 1, "score": float(score), **{
                key: v for key, v in encode_instance(binary).items() if key != "area"}})
        cv2.imwrite(str(out / f"{name}.png"), union.astype(np.uint8) * 255)
        images.append({"id": k, "file_name": f"{name}.png", "width": rgb.shape[1], "height": rgb.shape[0]})
    atomic_write_json(out / "results.json", results)
    atomic_write_json(out / "images.json", images)
    return len(images)
