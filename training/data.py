"""COCO instances to torchvision detection targets, in one place."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import cv2
import numpy as np
import torch
from pycocotools.coco import COCO


class CocoInstances(torch.utils.data.Dataset):
    """Images and their instances from a COCO instances JSON; every category becomes `dynamic` (1).

    Images without annotations are kept, with empty targets (they teach what is static).
    ``file_name`` is read relative to the JSON's folder, or to ``image_root`` when given.
    """

    def __init__(self, annotations: str | Path, image_root: str | Path | None = None, *, train: bool = True):
        self.path = Path(annotations)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such COCO file")
        with contextlib.redirect_stdout(io.StringIO()):
            self.coco = COCO(str(self.path))
        self.root = Path(image_root) if image_root else self.path.parent
        self.ids = sorted(self.coco.getImgIds())
        self.train = train

    def __len__(self) -> int:
        return len(self.ids)

    def image_path(self, index: int) -> Path:
        return self.root / self.coco.loadImgs(self.ids[index])[0]["file_name"]

    def __getitem__(self, index: int):
        info = self.coco.loadImgs(self.ids[index])[0]
        path = self.root / info["file_name"]
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise FileNotFoundError(f"{path}: image of {self.path} not readable")
        image = torch.from_numpy(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)).permute(2, 0, 1).float() / 255.0
        h, w = image.shape[1:]
        masks, boxes = [], []
        for ann in self.coco.loadAnns(self.coco.getAnnIds(imgIds=info["id"], iscrowd=False)):
            m = self.coco.annToMask(ann)
            if m.shape != (h, w) or not m.any():
                continue
            ys, xs = np.nonzero(m)
            boxes.append([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
            masks.append(m)
        target = {
            "boxes": torch.tensor(boxes, dtype=torch.float32).reshape(-1, 4),
            "labels": torch.ones(len(boxes), dtype=torch.int64),
            "masks": torch.from_numpy(np.stack(masks)) if masks else torch.zeros((0, h, w), dtype=torch.uint8),
            "image_id": int(info["id"]),
        }
        if self.train and torch.rand(1).item() < 0.5:  # horizontal flip
            image = image.flip(-1)
            target["masks"] = target["masks"].flip(-1)
            b = target["boxes"].clone()
            target["boxes"][:, 0], target["boxes"][:, 2] = w - b[:, 2], w - b[:, 0]
        return image, target


def collate(batch):
    return tuple(zip(*batch))


def mixed_indices(n_real: int, n_synth: int, generator: torch.Generator) -> tuple[list[int], list[int]]:
    """One epoch of the `mix` variant: as many synthetic images as real ones (50/50), drawn anew."""
    real = torch.randperm(n_real, generator=generator).tolist()
    synth = torch.randint(0, n_synth, (n_real,), generator=generator).tolist() if n_synth else []
    return real, synth
