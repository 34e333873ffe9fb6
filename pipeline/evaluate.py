"""``label evaluate``: score predicted masks against ground truth in CDnet, Cityscapes, mask or COCO form.

Every format comes down to pairs of (predicted mask, ground truth, scored pixels) per frame;
pixel counts are pooled per frame, per clip, per sequence (a CDnet folder, a Cityscapes city)
and overall, and the mean of per-frame F1 is reported beside the pooled F1.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from . import store
from .errors import UserError
from .export import MANIFEST
from .metrics import Counts, confusion
from .records import atomic_write_json, atomic_write_text

FORMATS = ("cdnet", "cityscapes", "masks", "coco")
CITYSCAPES_DYNAMIC = ("human", "vehicle")  # categories fused into one dynamic class, with the `dynamic` label


@dataclass(frozen=True)
class Prediction:
    clip: str
    frame: str  # the frame's name (file stem)
    mask: np.ndarray  # (H, W) bool
    source: str | None = None  # the clip's source path, for a run directory


@dataclass
class FrameScore:
    clip: str
    sequence: str
    frame: str
    counts: Counts

    @property
    def f1(self) -> float:
        """Per-frame F1; a frame with no positive in either mask scores 1 (nothing to find, nothing found)."""
        c = self.counts
        return 1.0 if c.tp + c.fp + c.fn == 0 else c.f1


def predictions(path: Path) -> Iterator[Prediction]:
    """The query masks of a run directory, or every PNG mask under a folder (clip = its parent folder)."""
    path = Path(path)
    if (path / MANIFEST).is_file():
        manifest = json.loads((path / MANIFEST).read_text())
        for clip in (c for c in manifest["clips"] if c["status"] == "ok"):
            group = store.clip_group(path, clip["name"], mode="r")
            for q, name in enumerate(group.attrs["query_names"]):
                yield Prediction(clip["name"], name, group["instances"][q] > 0, clip["source"]["path"])
        return
    if not path.is_dir():
        raise UserError(f"{path}: neither a run directory nor a folder of masks")
    files = sorted(path.rglob("*.png"))
    if not files:
        raise UserError(f"{path}: no PNG masks in this folder")
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise UserError(f"{f}: not a readable mask")
        yield Prediction(f.parent.name if f.parent != path else path.name, f.stem, img > 0)


def _fit(pred: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    if pred.shape == shape:
        return pred
    return cv2.resize(pred.astype(np.uint8), (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST).astype(bool)


def _number(name: str) -> int | None:
    m = re.search(r"(\d+)$", name)
    return int(m.group(1)) if m else None


def ground_truth_file(folder: Path, frame: str) -> Path | None:
    """A frame's ground-truth image in ``folder``: CDnet's ``gt%06d.png`` in a ``groundtruth/``
    folder (for frames named ``in000123``), else a mask with the frame's own stem."""
    folder = Path(folder)
    n = _number(frame)
    candidates = [folder / f"gt{n:06d}.png"] if n is not None and folder.name == "groundtruth" else []
    candidates += [folder / f"{frame}{suffix}" for suffix in (".png", ".bmp", ".tif")]
    return next((c for c in candidates if c.is_file()), None)


def score_cdnet(preds, gt_dir: Path) -> Iterator[FrameScore]:
    """CDnet rules: ROI.bmp, temporalROI.txt, GT 255 positive, 0 and 50 negative, 85 and 170 ignored."""
    gt_dir = Path(gt_dir)
    folder = gt_dir / "groundtruth"
    if not folder.is_dir():
        raise UserError(f"{gt_dir}: no groundtruth/ folder (CDnet layout)")
    roi = None
    if (gt_dir / "ROI.bmp").is_file():
        roi = cv2.imread(str(gt_dir / "ROI.bmp"), cv2.IMREAD_GRAYSCALE) > 0
    first, last = 1, 10**9
    if (gt_dir / "temporalROI.txt").is_file():
        try:
            first, last = (int(v) for v in (gt_dir / "temporalROI.txt").read_text().split()[:2])
        except ValueError:
            raise UserError(f"{gt_dir / 'temporalROI.txt'}: expected two frame numbers") from None
    for p in preds:
        n = _number(p.frame)
        if n is None or not first <= n <= last:
            continue
        gt_file = ground_truth_file(folder, p.frame)
        if gt_file is None:
            continue
        gt = cv2.imread(str(gt_file), cv2.IMREAD_GRAYSCALE)
        r = roi if roi is not None and roi.shape == gt.shape else None
        yield FrameScore(p.clip, gt_dir.name, p.frame, confusion(_fit(p.mask, gt.shape), gt, r))


def cityscapes_label_ids(categories=CITYSCAPES_DYNAMIC, extra=("dynamic",)):
    """Positive and ignored label ids from the official table (``cityscapesscripts``)."""
    from cityscapesscripts.helpers.labels import labels

    positive = {l.id for l in labels if (l.category in categories or l.name in extra) and l.id >= 0}
    ignored = {l.id for l in labels if l.category == "void" and l.id not in positive}
    return positive, ignored


def score_cityscapes(preds, gt_dir: Path, categories=CITYSCAPES_DYNAMIC) -> Iterator[FrameScore]:
    """gtFine ``labelIds`` (or ``instanceIds``): dynamic classes fused, void pixels not scored, per city."""
    positive, ignored = cityscapes_label_ids(categories)
    index = {}
    for f in Path(gt_dir).rglob("*_gtFine_*Ids.png"):
        prefix, kind = f.name.split("_gtFine_")
        if kind in ("labelIds.png", "instanceIds.png"):
            if kind == "labelIds.png" or prefix not in index:
                index[prefix] = f
    if not index:
        raise UserError(f"{gt_dir}: no Cityscapes gtFine *_gtFine_labelIds.png files")
    for p in preds:
        prefix = p.frame.split("_leftImg8bit")[0].split("_gtFine")[0]
        f = index.get(prefix)
        if f is None:
            continue
        ids = cv2.imread(str(f), cv2.IMREAD_UNCHANGED).astype(np.int64)
        if f.name.endswith("instanceIds.png"):
            ids = np.where(ids >= 1000, ids // 1000, ids)
        gt = np.where(np.isin(ids, list(positive)), 255, 0).astype(np.uint8)
        scored = ~np.isin(ids, list(ignored))
        yield FrameScore(p.clip, prefix.split("_")[0], p.frame, confusion(_fit(p.mask, gt.shape), gt, scored))


def score_masks(preds, gt_dir: Path) -> Iterator[FrameScore]:
    """A folder of binary masks named like the frames (any value > 0 is dynamic)."""
    index = {f.stem: f for f in Path(gt_dir).rglob("*") if f.suffix.lower() in (".png", ".bmp", ".tif")}
    if not index:
        raise UserError(f"{gt_dir}: no mask images")
    for p in preds:
        f = index.get(p.frame)
        if f is None:
            continue
        gt = (cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) > 0).astype(np.uint8) * 255
        yield FrameScore(p.clip, f.parent.name, p.frame, confusion(_fit(p.mask, gt.shape), gt))


def score_coco(preds, gt_json: Path) -> Iterator[FrameScore]:
    """A COCO instances JSON: the union of an image's annotations, matched by the file name's stem."""
    from pycocotools.coco import COCO

    with contextlib.redirect_stdout(io.StringIO()):  # COCO() prints its progress
        coco = COCO(str(gt_json))
    by_stem = {Path(i["file_name"]).stem: i for i in coco.dataset.get("images", [])}
    for p in preds:
        img = by_stem.get(p.frame)
        if img is None:
            continue
        gt = np.zeros((img["height"], img["width"]), np.uint8)
        for ann in coco.loadAnns(coco.getAnnIds(imgIds=img["id"])):
            gt |= coco.annToMask(ann).astype(np.uint8)
        yield FrameScore(p.clip, Path(gt_json).stem, p.frame, confusion(_fit(p.mask, gt.shape), gt * 255))


def _group(scores: list[FrameScore], key) -> dict:
    out = {}
    for s in scores:
        out.setdefault(key(s), []).append(s)
    return out


def summarize(scores: list[FrameScore]) -> dict:
    """Pooled counts and the mean per-frame F1."""
    total = Counts()
    for s in scores:
        total += s.counts
    f1s = [s.f1 for s in scores]
    return {**total.as_dict(), "frames": len(scores), "mean_frame_f1": float(np.mean(f1s)) if f1s else float("nan")}


def evaluate(pred_path: Path, gt_path: Path, fmt: str = "cdnet", *, categories=CITYSCAPES_DYNAMIC) -> dict:
    """Score predictions; returns ``{"frames": [...], "clips": {...}, "sequences": {...}, "overall": {...}}``."""
    if fmt not in FORMATS:
        raise UserError(f"--format {fmt}: use one of {', '.join(FORMATS)}")
    gt_path = Path(gt_path)
    if not gt_path.exists():
        raise UserError(f"--gt {gt_path}: no such file or folder")
    preds = list(predictions(Path(pred_path)))
    if fmt == "cdnet":  # a run of several clips: score those whose frames come from this CDnet folder
        inside = [p for p in preds if p.source and Path(p.source).resolve().is_relative_to(gt_path.resolve())]
        preds = inside or preds
    scorer = {"cdnet": score_cdnet, "masks": score_masks, "coco": score_coco}.get(fmt)
    scores = list(score_cityscapes(preds, gt_path, categories) if fmt == "cityscapes" else scorer(preds, gt_path))
    if not scores:
        raise UserError(f"--gt {gt_path}: no predicted frame has ground truth there (format {fmt})")
    return {
        "format": fmt,
        "ground_truth": str(gt_path),
        "predictions": str(pred_path),
        "frames": [{"clip": s.clip, "sequence": s.sequence, "frame": s.frame, **s.counts.as_dict(), "f1": s.f1}
                   for s in scores],
        "clips": {k: summarize(v) for k, v in _group(scores, lambda s: s.clip).items()},
        "sequences": {k: summarize(v) for k, v in _group(scores, lambda s: s.sequence).items()},
        "overall": summarize(scores),
    }


def write_results(result: dict, folder: Path) -> list[Path]:
    """``evaluation.json`` and ``evaluation_frames.csv`` / ``evaluation_summary.csv`` in ``folder``."""
    folder = Path(folder)
    atomic_write_json(folder / "evaluation.json", result)
    cols = ["tp", "fp", "fn", "precision", "recall", "f1"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["clip", "sequence", "frame", *cols])
    for r in result["frames"]:
        w.writerow([r["clip"], r["sequence"], r["frame"], *(r[c] for c in cols)])
    atomic_write_text(folder / "evaluation_frames.csv", buf.getvalue())
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["level", "name", "frames", *cols, "mean_frame_f1"])
    for level in ("clips", "sequences"):
        for name, s in result[level].items():
            w.writerow([level[:-1], name, s["frames"], *(s[c] for c in cols), s["mean_frame_f1"]])
    s = result["overall"]
    w.writerow(["overall", "", s["frames"], *(s[c] for c in cols), s["mean_frame_f1"]])
    atomic_write_text(folder / "evaluation_summary.csv", buf.getvalue())
    return [folder / "evaluation.json", folder / "evaluation_frames.csv", folder / "evaluation_summary.csv"]
