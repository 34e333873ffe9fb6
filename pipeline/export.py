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


def _write_mask(folder: Path, clip: str, frame_name: str, labels: np.ndarray) -> None:
    """The binary mask (0/255, the union of the instances) of one query frame."""
    _atomic_image(folder / clip / f"{frame_name}.png", (labels > 0).astype(np.uint8) * 255)


def export_clip(run_dir: Path, name: str, export: dict, masks_dir: Path | None = None) -> list[dict]:
    """Write one clip's query frames (and binary masks) and encode its instances.

    Returns one entry per query frame: the image's facts, its path and its annotations
    (without ids), for :func:`coco_dataset`. Clips are independent, so a run exports them in
    parallel on its scheduler.
    """
    run_dir = Path(run_dir)
    ext = export["image_format"]
    params = [cv2.IMWRITE_JPEG_QUALITY, export["jpeg_quality"]] if ext == "jpg" else []
    group = store.clip_group(run_dir, name, mode="r")
    attrs = group.attrs
    entries = []
    for q, (i, frame_name) in enumerate(zip(attrs["tfs"], attrs["query_names"])):
        path = run_dir / "images" / name / f"{frame_name}.{ext}"
        _atomic_image(path, cv2.cvtColor(group["ofs"][i], cv2.COLOR_RGB2BGR), params)
        labels = group["instances"][q]
        if masks_dir is not None:
            _write_mask(Path(masks_dir), name, frame_name, labels)
        annotations = []
        for inst in range(1, int(labels.max()) + 1):
            binary = labels == inst
            if not binary.any():
                continue
            ann = {"category_id": 1, "iscrowd": 0, **encode_instance(binary)}
            if export["polygons"]:
                polys = polygons(binary)
                if polys:
                    ann["segmentation"] = polys
            annotations.append(ann)
        entries.append({"clip": name, "frame_name": frame_name, "source_frame": int(attrs["query_source_indices"][q]),
                        "width": int(attrs["width"]), "height": int(attrs["height"]), "path": str(path),
                        "annotations": annotations})
    return entries


def coco_dataset(manifest: dict, entries: list[dict], json_dir: Path) -> dict:
    """A COCO instances dataset of export entries, ids from 1 in the entries' order."""
    export = manifest["export"]
    images, annotations = [], []
    for e in entries:
        image_id = len(images) + 1
        images.append({"id": image_id, "file_name": os.path.relpath(e["path"], json_dir), "width": e["width"],
                       "height": e["height"], "clip": e["clip"], "source_frame": e["source_frame"],
                       "frame_name": e["frame_name"]})
        for ann in e["annotations"]:
            annotations.append({"id": len(annotations) + 1, "image_id": image_id, **ann})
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


def export_coco(run_dir: Path, out: Path | None = None, *, overwrite: bool = False,
                entries: dict[str, list[dict]] | None = None) -> list[Path]:
    """Write the COCO instances JSON (and train/val files when the workflow asks for a split).

    ``entries`` are the clips' :func:`export_clip` results when the run made them already.
    """
    run_dir = Path(run_dir)
    manifest = read_manifest(run_dir)
    out = Path(out) if out else run_dir / "instances.json"
    clips = ok_clips(manifest)
    targets = [(out, clips)]
    split = manifest["export"].get("split")
    if split:
        train, val = split_clips(clips, split["val_fraction"], split["seed"])
        targets += [(out.with_name(f"{out.stem}_train.json"), train), (out.with_name(f"{out.stem}_val.json"), val)]
    for path, _ in targets:
        _check_overwrite(path, overwrite)
    if entries is None:
        entries = {name: export_clip(run_dir, name, manifest["export"]) for name in clips}
    written = []
    for path, subset in targets:
        subset_entries = [e for name in subset for e in entries[name]]
        atomic_write_json(path, coco_dataset(manifest, subset_entries, path.parent.resolve()))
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
            _write_mask(out, name, frame_name, group["instances"][q])
            n += 1
    return n
