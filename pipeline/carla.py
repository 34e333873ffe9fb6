"""``label import carla``: CARLA renderings with raw semantic segmentation to COCO instances.

The class tag is in the red channel of the segmentation PNG. The tag table differs between
CARLA 0.8 and 0.9.x, so which tags are dynamic is a setting.
"""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path

import cv2
import numpy as np

from .errors import UserError
from .export import encode_instance
from .records import atomic_write_json

# CARLA 0.8: 4 Pedestrians, 10 Vehicles. CARLA 0.9.x (until 0.9.13): 4 Pedestrian, 10 Vehicles;
# 0.9.14+ uses the Cityscapes-like table (12 Pedestrian, 13 Rider, 14 Car, 15 Truck, 16 Bus,
# 17 Train, 18 Motorcycle, 19 Bicycle).
TAG_TABLES = {"0.8": (4, 10), "0.9": (4, 10), "0.9.14": (12, 13, 14, 15, 16, 17, 18, 19)}


def dynamic_mask(seg_bgr: np.ndarray, tags, exclude: np.ndarray | None = None) -> np.ndarray:
    """Pixels whose tag (red channel) is dynamic, outside the excluded region."""
    mask = np.isin(seg_bgr[..., 2], list(tags))
    if exclude is not None:
        mask &= ~exclude
    return mask


def exclusion(shape, bottom_rows: int = 0, mask_file: Path | None = None) -> np.ndarray | None:
    """The fixed region left out (the ego car's hood): the bottom rows and/or a mask image (non-zero)."""
    out = np.zeros(shape, bool)
    if bottom_rows:
        out[-bottom_rows:] = True
    if mask_file is not None:
        m = cv2.imread(str(mask_file), cv2.IMREAD_GRAYSCALE)
        if m is None:
            raise UserError(f"{mask_file}: not a readable mask image")
        if m.shape != shape:
            raise UserError(f"{mask_file}: is {m.shape[1]}x{m.shape[0]}, the frames are {shape[1]}x{shape[0]}")
        out |= m > 0
    return out if out.any() else None


def import_carla(rgb_dir: Path, seg_dir: Path, out: Path, *, tags=TAG_TABLES["0.8"], min_area: int = 50,
                 exclude_bottom: int = 0, exclude_mask: Path | None = None, category: str = "dynamic") -> dict:
    """Write a COCO instances JSON: one instance per connected component of the dynamic tags."""
    rgb_dir, seg_dir, out = Path(rgb_dir), Path(seg_dir), Path(out)
    segs = sorted(p for p in seg_dir.iterdir() if p.suffix.lower() == ".png") if seg_dir.is_dir() else []
    if not segs:
        raise UserError(f"{seg_dir}: no segmentation PNGs")
    images, annotations = [], []
    for seg_path in segs:
        rgb_path = rgb_dir / seg_path.name
        if not rgb_path.is_file():
            raise UserError(f"{rgb_path}: no RGB frame for {seg_path}")
        seg = cv2.imread(str(seg_path), cv2.IMREAD_COLOR)
        if seg is None:
            raise UserError(f"{seg_path}: not a readable PNG")
        h, w = seg.shape[:2]
        mask = dynamic_mask(seg, tags, exclusion((h, w), exclude_bottom, exclude_mask))
        image_id = len(images) + 1
        images.append({"id": image_id, "file_name": os.path.relpath(rgb_path.resolve(), out.parent.resolve()),
                       "width": w, "height": h})
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
        for k in range(1, n):
            if stats[k, cv2.CC_STAT_AREA] < min_area:
                continue
            annotations.append({"id": len(annotations) + 1, "image_id": image_id, "category_id": 1, "iscrowd": 0,
                                **encode_instance(labels == k)})
    data = {"info": {"description": "dynlabel import of CARLA renderings", "tags": list(tags),
                     "date_created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")},
            "licenses": [], "images": images, "annotations": annotations,
            "categories": [{"id": 1, "name": category, "supercategory": category}]}
    atomic_write_json(out, data)
    return data
