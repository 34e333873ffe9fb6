"""Deterministic demo clips from a static camera, with exact ground truth, in the CDnet layout.

Each clip: a textured background, sensor noise, a slow global lighting drift, and several
moving objects of different shapes, sizes and speeds, one of which stops for a while. The
ground truth marks every object pixel of every frame 255 and everything else 0. Optionally
objects cast shadows (ground truth 50, CDnet's "shadow", a negative) and the camera shakes
(a random translation per frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np


@dataclass(frozen=True)
class MovingObject:
    shape: str  # "rect", "ellipse" or "triangle"
    size: tuple[int, int]  # (width, height) in pixels
    start: tuple[float, float]  # centre (x, y) at frame 0
    velocity: tuple[float, float]  # pixels per frame
    colour: tuple[int, int, int]
    stop: tuple[int, int] | None = None  # frames [a, b) during which it stands still

    def centre(self, t: int) -> tuple[float, float]:
        moving = t
        if self.stop is not None:
            a, b = self.stop
            moving = t if t < a else a if t < b else t - (b - a)
        return self.start[0] + self.velocity[0] * moving, self.start[1] + self.velocity[1] * moving


def _background(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    base = np.empty((height, width, 3), np.float32)
    for c in range(3):
        coarse = rng.normal(0, 1, (height // 16 + 2, width // 16 + 2)).astype(np.float32)
        layer = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC)
        fine = cv2.GaussianBlur(rng.normal(0, 1, (height, width)).astype(np.float32), (0, 0), 1.5)
        base[..., c] = 110 + 18 * layer + 10 * fine + 15 * c
    # static structure: a road band and a few "buildings"
    road_top = int(height * 0.55)
    base[road_top:] = 0.6 * base[road_top:] + 0.4 * 90
    for _ in range(5):
        x, w = int(rng.integers(0, width - 20)), int(rng.integers(15, max(16, width // 5)))
        h = int(rng.integers(height // 8, height // 3))
        tone = rng.uniform(60, 200, 3)
        base[road_top - h : road_top, x : x + w] = 0.7 * tone + 0.3 * base[road_top - h : road_top, x : x + w]
    cv2.line(base, (0, int(height * 0.78)), (width, int(height * 0.78)), (200, 200, 200), max(1, height // 80))
    return base


def _objects(rng: np.random.Generator, width: int, height: int, frames: int) -> list[MovingObject]:
    s = height / 240.0
    specs = [
        ("rect", (60, 28), 1.5),  # a car, fast
        ("ellipse", (14, 34), 0.5),  # a pedestrian, slow
        ("triangle", (36, 30), 1.0),
        ("rect", (90, 40), 1.3),  # a bus that stops for a while
        ("ellipse", (22, 22), 0.8),
    ]
    out = []
    for k, (shape, (w, h), speed) in enumerate(specs):
        w, h = max(4, int(w * s)), max(4, int(h * s))
        y = height * (0.45 + 0.1 * k) + rng.uniform(-5, 5) * s
        direction = 1 if k % 2 == 0 else -1
        span = width + w
        v = direction * speed * span / frames * rng.uniform(0.9, 1.1)
        x0 = -w / 2 + rng.uniform(0, 0.3) * width if direction > 0 else width + w / 2 - rng.uniform(0, 0.3) * width
        colour = tuple(int(c) for c in rng.integers(20, 236, 3))
        stop = (frames // 3, frames // 3 + frames // 8) if k == 3 else None
        out.append(MovingObject(shape, (w, h), (x0, min(y, height - h / 2)), (v, 0.0), colour, stop))
    return out


def _shadow(shape: tuple[int, int], obj: MovingObject, t: int) -> np.ndarray:
    """A soft-edged ellipse below and behind the object, as from a low sun."""
    cx, cy = obj.centre(t)
    w, h = obj.size
    out = np.zeros(shape, np.uint8)
    cv2.ellipse(out, (int(cx + w * 0.25), int(cy + h * 0.55)), (int(w * 0.6), max(2, int(h * 0.3))), 0, 0, 360, 1, -1)
    return out.astype(bool)


def _draw(canvas: np.ndarray, mask: np.ndarray, obj: MovingObject, t: int, texture: np.ndarray) -> None:
    cx, cy = obj.centre(t)
    w, h = obj.size
    shape_mask = np.zeros(mask.shape, np.uint8)
    if obj.shape == "rect":
        cv2.rectangle(shape_mask, (int(cx - w / 2), int(cy - h / 2)), (int(cx + w / 2), int(cy + h / 2)), 1, -1)
    elif obj.shape == "ellipse":
        cv2.ellipse(shape_mask, (int(cx), int(cy)), (w // 2, h // 2), 0, 0, 360, 1, -1)
    else:
        pts = np.array([[cx - w / 2, cy + h / 2], [cx + w / 2, cy + h / 2], [cx, cy - h / 2]], np.int32)
        cv2.fillPoly(shape_mask, [pts], 1)
    sel = shape_mask.astype(bool)
    canvas[sel] = np.asarray(obj.colour, np.float32) + texture[sel][:, None]
    mask |= sel


def shake_offsets(seed: int, shake: float, frames: int) -> np.ndarray:
    """(frames, 2): the camera translation (dx, dy) in pixels that :func:`generate_clip` gives each frame."""
    rng = np.random.default_rng(seed + 7919)  # its own stream: the scene is the same with or without shake
    return np.array([rng.normal(0, shake, 2) for _ in range(frames)]).reshape(frames, 2)


def generate_clip(
    folder: Path,
    *,
    frames: int = 90,
    width: int = 320,
    height: int = 240,
    seed: int = 0,
    shadows: bool = False,
    shake: float = 0.0,
    image_format: str = "png",
) -> None:
    """Write ``folder/input/in%06d.png`` and ``folder/groundtruth/gt%06d.png`` (frames from 1).

    ``shadows`` darkens a region beside every object (ground truth 50); ``shake`` is the
    standard deviation in pixels of a random camera translation per frame.
    """
    rng = np.random.default_rng(seed)
    background = _background(rng, width, height)
    objects = _objects(rng, width, height, frames)
    textures = [cv2.GaussianBlur(rng.normal(0, 14, (height, width)).astype(np.float32), (0, 0), 1.0) for _ in objects]
    offsets = shake_offsets(seed, shake, frames) if shake else None
    (folder / "input").mkdir(parents=True, exist_ok=True)
    (folder / "groundtruth").mkdir(parents=True, exist_ok=True)
    for t in range(frames):
        canvas = background.copy()
        gt = np.zeros((height, width), bool)
        shade = np.zeros((height, width), bool)
        if shadows:
            for obj in objects:
                shade |= _shadow(gt.shape, obj, t)
            canvas[shade] *= 0.55
        for obj, tex in zip(objects, textures):
            _draw(canvas, gt, obj, t, tex)
        labels = np.where(gt, 255, np.where(shade, 50, 0)).astype(np.uint8)
        if shake:
            dx, dy = offsets[t]
            m = np.float32([[1, 0, dx], [0, 1, dy]])
            canvas = cv2.warpAffine(canvas, m, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
            labels = cv2.warpAffine(labels, m, (width, height), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REFLECT)
        gain = 1.0 + 0.06 * np.sin(2 * np.pi * t / frames)  # slow global lighting drift
        frame = canvas * gain + rng.normal(0, 3.0, canvas.shape)  # sensor noise
        rgb = np.clip(frame, 0, 255).astype(np.uint8)
        cv2.imwrite(str(folder / "input" / f"in{t + 1:06d}.{image_format}"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                    [cv2.IMWRITE_JPEG_QUALITY, 92] if image_format == "jpg" else [])
        cv2.imwrite(str(folder / "groundtruth" / f"gt{t + 1:06d}.png"), labels)


def ensure_demo(directory: Path, *, clips: int, frames: int, width: int, height: int, seed: int,
                shadows: bool = False, shake: float = 0.0) -> list[Path]:
    """Generate the demo clips that are missing (a clip is complete when its last GT file exists)."""
    made = []
    for k in range(clips):
        folder = Path(directory) / f"street-{k + 1:02d}"
        complete = (folder / "groundtruth" / f"gt{frames:06d}.png").exists() and len(
            list((folder / "input").glob("in*.png"))
        ) == frames
        if not complete:
            generate_clip(folder, frames=frames, width=width, height=height, seed=seed * 1000 + k,
                          shadows=shadows, shake=shake)
            made.append(folder)
    return made
