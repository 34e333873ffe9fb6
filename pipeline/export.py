"""Exports of a finished run: COCO instances JSON with its images, and per-frame binary masks."""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path

import cv2
import numpy as np
from pycocotools import mask as mask_utils

from . import __version__, store
from .errors import UserError
from .records import atomic_write_json

MANIFEST = "manifest.json"


def read_manifest(run_dir: Path) -> dict:
    path = Path(run_dir) / MANIFEST
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"{run_dir}: not a run directory (no {MANIFEST}); run `label run` first") from None
    except json.JSONDecodeError as exc:
        raise UserError(f"{path}: unreadable manifest ({exc})") from None


def _atomic_image(path: Path, image: np.ndarray, params: list[int] | None = None) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(path.suffix, image, params or [])
    if not ok:
        raise UserError(f"{path}: could not encode the image")
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(buf.tobytes())
    os.replace(tmp, path)


def encode_instance(binary: np.ndarray) -> dict:
    """Compressed RLE with str counts, area and bbox of one binary mask, all from pycocotools."""
    rle = mask_utils.encode(np.asfortranarray(binary.astype(np.uint8)))
    area = float(mask_utils.area(rle))
    bbox = [float(v) for v in mask_utils.toBbox(rle)]
    rle["counts"] = rle["counts"].decode("ascii")
    return {"segmentation": rle, "area": area, "bbox": bbox}


def polygons(binary: np.ndarray) -> list[list[float]]:
    """Outer contours of a mask as COCO polygons (holes are not representable there)."""
    contours, _ = cv2.findContours(binary.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return [c.reshape(-1).astype(float).tolist() for c in contours if len(c) >= 3]


def ok_clips(manifest: dict, only: list[str] | None = None) -> list[str]:
    names = [c["name"] for c in manifest["clips"] if c["status"] == "ok"]
    return [n for n in names if only is None or n in only]


def write_query_images(run_dir: Path, manifest: dict) -> dict[tuple[str, int], Path]:
    """Write each query frame of every finished clip under ``RUN_DIR/images/<clip>/``."""
    export = manifest["export"]
    ext = export["image_format"]
    params = [cv2.IMWRITE_JPEG_QUALITY, export["jpeg_quality"]] if ext == "jpg" else []
    paths = {}
    for name in ok_clips(manifest):
        group = store.clip_group(run_dir, name, mode="r")
        for q, (i, frame_name) in enumerate(zip(group.attrs["tfs"], group.attrs["query_names"])):
            path = run_dir / "images" / name / f"{frame_name}.{ext}"
            _atomic_image(path, cv2.cvtColor(group["ofs"][i], cv2.COLOR_RGB2BGR), params)
            paths[(name, q)] = path
    return paths


def coco_dataset(run_dir: Path, manifest: dict, json_dir: Path, image_paths: dict, clips: list[str]) -> dict:
    export = manifest["export"]
    images, annotations = [], []
    for name in clips:
        group = store.clip_group(run_dir, name, mode="r")
        attrs = group.attrs
        for q in range(len(attrs["tfs"])):
            image_id = len(images) + 1
            images.append(
                {
                    "id": image_id,
                    "file_name": os.path.relpath(image_paths[(name, q)], json_dir),
                    "width": int(attrs["width"]),
                    "height": int(attrs["height"]),
                    "clip": name,
                    "source_frame": int(attrs["query_source_indices"][q]),
                    "frame_name": attrs["query_names"][q],
                }
            )
            labels = group["instances"][q]
            for inst in range(1, int(labels.max()) + 1):
                binary = labels == inst
                if not binary.any():
                    continue
                ann = {"id": len(annotations) + 1, "image_id": image_id, "category_id": 1, "iscrowd": 0,
                       **encode_instance(binary)}
                if export["polygons"]:
                    polys = polygons(binary)
                    if polys:
                        ann["segmentation"] = polys
                annotations.append(ann)
    return {
        "info": {
            "description": f"dynlabel labels of workflow {manifest['workflow']['name']}",
            "version": __version__,
            "date_created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "workflow": manifest["workflow"],
            "parameters": manifest["settings"],
        },
        "licenses": [],
        "images": images,
        "annotations": annotations,
        "categories": [{"id": 1, "name": export["category"], "supercategory": export["category"]}],
    }


def split_clips(clips: list[str], val_fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """Split clip names into train and val; every clip lands in exactly one."""
    if len(clips) < 2:
        return list(clips), []
    rng = np.random.default_rng(seed)
    order = [clips[i] for i in rng.permutation(len(clips))]
    n_val = min(len(clips) - 1, max(1, round(val_fraction * len(clips))))
    val = set(order[:n_val])
    return [c for c in clips if c not in val], [c for c in clips if c in val]


def _check_overwrite(path: Path, overwrite: bool) -> None:
    if path.exists() and not overwrite:
        try:
            ours = json.loads(path.read_text(encoding="utf-8")).get("info", {}).get("description", "")
        except (json.JSONDecodeError, UnicodeDecodeError, AttributeError):
            ours = ""
        if not ours.startswith("dynlabel"):
            raise UserError(f"{path}: exists and was not written by dynlabel; pass --overwrite to replace it")


def export_coco(run_dir: Path, out: Path | None = None, *, overwrite: bool = False) -> list[Path]:
    """Write the COCO instances JSON (and train/val files when the workflow asks for a split)."""
    run_dir = Path(run_dir)
    manifest = read_manifest(run_dir)
    out = Path(out) if out else run_dir / "instances.json"
    _check_overwrite(out, overwrite)
    image_paths = write_query_images(run_dir, manifest)
    clips = ok_clips(manifest)
    written = []
    targets = [(out, clips)]
    split = manifest["export"].get("split")
    if split:
        train, val = split_clips(clips, split["val_fraction"], split["seed"])
        targets += [(out.with_name(f"{out.stem}_train.json"), train), (out.with_name(f"{out.stem}_val.json"), val)]
    for path, subset in targets:
        _check_overwrite(path, overwrite)
        atomic_write_json(path, coco_dataset(run_dir, manifest, path.parent.resolve(), image_paths, subset))
        written.append(path)
    return written


def export_masks(run_dir: Path, out: Path | None = None) -> int:
    """One binary PNG (0/255) per query frame, ``<out>/<clip>/<frame>.png``; returns the count."""
    run_dir = Path(run_dir)
    manifest = read_manifest(run_dir)
    out = Path(out) if out else run_dir / "masks"
    n = 0
    for name in ok_clips(manifest):
        group = store.clip_group(run_dir, name, mode="r")
        for q, frame_name in enumerate(group.attrs["query_names"]):
            mask = (group["instances"][q] > 0).astype(np.uint8) * 255
            _atomic_image(out / name / f"{frame_name}.png", mask)
            n += 1
    return n
