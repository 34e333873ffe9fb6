"""Clips: discovery from a workflow's ``clips:`` entries, and streaming decode of the OFS frames."""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from natsort import natsorted

from .errors import ClipError, WorkflowError

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff"}
VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".webm", ".wmv"}


@dataclass(frozen=True)
class Clip:
    """One clip: a source frame range of a video file or an image folder."""

    name: str
    kind: str  # "video" or "images"
    path: Path
    start: int = 0
    stop: int | None = None
    ground_truth: Path | None = None

    def describe(self) -> dict:
        return {
            "kind": self.kind,
            "path": str(self.path),
            "start": self.start,
            "stop": self.stop,
            "ground_truth": str(self.ground_truth) if self.ground_truth else None,
        }


@dataclass(frozen=True)
class Frame:
    source_index: int
    name: str  # file stem, or frame_000123 for a video
    rgb: np.ndarray


def safe_name(text: str) -> str:
    """A clip name that is safe as one path component."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-.")
    return name or "clip"


def image_files(folder: Path) -> list[Path]:
    """Image files of a folder in natural order."""
    return natsorted(
        (p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()),
        key=lambda p: p.name,
    )


def _frames_folder(path: Path) -> tuple[Path, Path | None]:
    """The folder holding the frames, and the CDnet ground truth beside it if any."""
    if (path / "input").is_dir():
        gt = path / "groundtruth"
        return path / "input", gt if gt.is_dir() else None
    return path, None


def source_frame_count(kind: str, path: Path) -> int:
    if kind == "images":
        return len(image_files(path))
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise ClipError(f"{path}: cannot open the video")
        return max(0, int(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
    finally:
        cap.release()


def expand_clips(workflow, known: frozenset[str] = frozenset()) -> list[Clip]:
    """All clips of a workflow, with globs expanded and long recordings cut into segments.

    ``known`` names the clips an earlier run in the run directory holds: such a clip whose
    path has gone is kept (it then fails as "source removed") rather than refused.

    Raises
    ------
    WorkflowError
        For a path or glob that matches nothing, a file that is neither a video nor
        an image folder, or two clips with one name.
    """
    problems: list[str] = []
    clips: list[Clip] = []
    for i, spec in enumerate(workflow.clips):
        field = f"clips.{i}.path"
        pattern = str(workflow.resolve(spec.path))
        matches = natsorted(glob.glob(pattern)) if glob.has_magic(pattern) else [pattern]
        matches = [m for m in matches if os.path.exists(m)]
        if glob.has_magic(pattern):  # a glob takes the videos and folders it matches, nothing else
            matches = [m for m in matches if os.path.isdir(m) or Path(m).suffix.lower() in VIDEO_SUFFIXES]
        if not matches and not glob.has_magic(pattern):
            gone = Path(pattern)
            name = safe_name(spec.name or gone.stem or gone.name)
            if name in known and not spec.segment:
                kind = "video" if gone.suffix.lower() in VIDEO_SUFFIXES else "images"
                clips.append(Clip(name, kind, gone, spec.start, spec.stop, None))
                continue
        if not matches:
            what = "glob matches no video or folder" if glob.has_magic(pattern) else "no such file or folder"
            problems.append(f"{field}: {what}: {pattern} (data/README.md says how to add clips)")
            continue
        gt_override = workflow.resolve(spec.ground_truth) if spec.ground_truth else None
        if gt_override is not None and not gt_override.is_dir():
            problems.append(f"clips.{i}.ground_truth: no such folder: {gt_override}")
            gt_override = None
        for m in matches:
            path = Path(m)
            if path.is_dir():
                kind = "images"
                frames_dir, gt = _frames_folder(path)
                base = path.name
                path = frames_dir
            elif path.suffix.lower() in VIDEO_SUFFIXES:
                kind, gt, base = "video", None, path.stem
            else:
                problems.append(f"{field}: {m} is neither a video ({', '.join(sorted(VIDEO_SUFFIXES))}) nor a folder")
                continue
            name = safe_name(spec.name if spec.name and len(matches) == 1 else base)
            if spec.name and len(matches) > 1:
                name = safe_name(f"{spec.name}-{base}")
            gt = gt_override or gt
            if spec.segment:
                stop = spec.stop
                if stop is None:
                    try:
                        stop = source_frame_count(kind, path)
                    except ClipError as exc:
                        problems.append(f"{field}: {exc}")
                        continue
                starts = range(spec.start, stop, spec.segment)
                for k, s in enumerate(starts):
                    clips.append(Clip(f"{name}-seg{k:03d}", kind, path, s, min(s + spec.segment, stop), gt))
            else:
                clips.append(Clip(name, kind, path, spec.start, spec.stop, gt))
    seen: dict[str, Clip] = {}
    for c in clips:
        if c.name in seen:
            problems.append(f"clips: two clips are named {c.name!r} ({seen[c.name].path}, {c.path}); give each a `name`")
        seen[c.name] = c
    if problems:
        raise WorkflowError(workflow.source, problems)
    return clips


def _source_files(clip: Clip) -> list[Path]:
    return [clip.path] if clip.kind == "video" else image_files(clip.path)[clip.start : clip.stop]


def fingerprint(clip: Clip, cache: Path | None = None) -> dict:
    """Size, mtime and content hash of the files behind a clip's frame range.

    With ``cache`` (a JSON file), the content hash of files whose names, sizes and
    modification times are unchanged is taken from there, as DVC does, so that an
    unchanged recording is not read again on every run.
    """
    files = _source_files(clip)
    stats = [(f.name, st.st_size, st.st_mtime_ns) for f in files for st in [f.stat()]]
    size = sum(s for _, s, _ in stats)
    mtime = max((m for _, _, m in stats), default=0) / 1e9
    stat_key = hashlib.blake2b(repr(stats).encode(), digest_size=16).hexdigest()
    if cache is not None:
        try:
            cached = json.loads(cache.read_text())
            if cached.get("stat_key") == stat_key:
                return cached["fingerprint"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            pass
    h = hashlib.blake2b(digest_size=16)
    for f in files:
        h.update(f.name.encode())
        with open(f, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 22), b""):
                h.update(block)
    result = {"files": len(files), "size": size, "mtime": mtime, "blake2b": h.hexdigest()}
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_name(f".{cache.name}.tmp")
        tmp.write_text(json.dumps({"stat_key": stat_key, "fingerprint": result}))
        os.replace(tmp, cache)
    return result


def _resize_to(shape: tuple[int, int], resize) -> tuple[int, int] | None:
    """Target (width, height) of a resize setting for frames of (height, width)."""
    if resize is None:
        return None
    h, w = shape
    if resize.scale is not None:
        return max(1, round(w * resize.scale)), max(1, round(h * resize.scale))
    if resize.width and resize.height:
        return resize.width, resize.height
    if resize.width:
        return resize.width, max(1, round(h * resize.width / w))
    return max(1, round(w * resize.height / h)), resize.height


def iter_ofs(clip: Clip, step: int, max_frames: int | None = None, resize=None) -> Iterator[Frame]:
    """Decode a clip's OFS frames one at a time: every ``step``-th source frame of its range.

    Skipped video frames are only grabbed, not decoded to images. Nothing but the
    current frame is held in memory.

    Raises
    ------
    ClipError
        A video that cannot be opened, an unreadable image, or frames of different sizes.
    """
    target = None
    first_shape = None
    count = 0
    for index, name, rgb, where in _iter_source(clip, step):
        if rgb is None:
            raise ClipError(f"{where}: not a readable image")
        if first_shape is None:
            first_shape = rgb.shape[:2]
            target = _resize_to(first_shape, resize)
        elif rgb.shape[:2] != first_shape:
            raise ClipError(
                f"{where}: frame is {rgb.shape[1]}x{rgb.shape[0]}, the clip's first is "
                f"{first_shape[1]}x{first_shape[0]}; a clip needs one resolution"
            )
        if target is not None and target != (rgb.shape[1], rgb.shape[0]):
            rgb = cv2.resize(rgb, target, interpolation=cv2.INTER_AREA)
        yield Frame(index, name, rgb)
        count += 1
        if max_frames is not None and count >= max_frames:
            return


def _iter_source(clip: Clip, step: int):
    """(source index, name, RGB frame or None where unreadable, where) of every kept frame."""
    if clip.kind == "images":
        files = image_files(clip.path)
        stop = len(files) if clip.stop is None else min(clip.stop, len(files))
        for i in range(clip.start, stop, step):
            f = files[i]
            # decoded straight to RGB: the same pixels as BGR and a conversion, without the conversion
            yield i, safe_name(f.stem), cv2.imread(str(f), cv2.IMREAD_COLOR_RGB), f
        return
    cap = cv2.VideoCapture(str(clip.path))
    try:
        if not cap.isOpened():
            raise ClipError(f"{clip.path}: cannot open the video (corrupt, or a codec OpenCV lacks)")
        i = 0
        if clip.start:
            cap.set(cv2.CAP_PROP_POS_FRAMES, clip.start)
            if int(cap.get(cv2.CAP_PROP_POS_FRAMES)) == clip.start:
                i = clip.start
            else:  # no exact seek in this container: grab up to the start
                cap.release()
                cap = cv2.VideoCapture(str(clip.path))
        announced = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        while clip.stop is None or i < clip.stop:
            keep = i >= clip.start and (i - clip.start) % step == 0
            if keep:
                ok, bgr = cap.read()
                if ok:
                    yield i, f"frame_{i:06d}", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), f"{clip.path} frame {i}"
            else:
                ok = cap.grab()
            if not ok:
                expected = announced if clip.stop is None else min(announced, clip.stop)
                if announced > 0 and i < expected - max(2, expected // 100):
                    raise ClipError(
                        f"{clip.path}: the video stops decoding at frame {i} of the {announced} its container "
                        "announces (truncated or corrupt)"
                    )
                return
            i += 1
    finally:
        cap.release()


def video_fps(clip: Clip) -> float | None:
    if clip.kind != "video":
        return None
    cap = cv2.VideoCapture(str(clip.path))
    try:
        fps = cap.get(cv2.CAP_PROP_FPS) if cap.isOpened() else 0.0
    finally:
        cap.release()
    return fps if fps and fps > 0 else None
