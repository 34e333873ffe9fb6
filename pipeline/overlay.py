"""Instances drawn over a frame: a colour and a contour per instance."""

from __future__ import annotations

import cv2
import numpy as np


def instance_colours(n: int) -> np.ndarray:
    """``n`` distinct RGB colours (golden-ratio hues), deterministic."""
    hues = (np.arange(n) * 0.618033988749895 % 1.0 * 179).astype(np.uint8)
    hsv = np.stack([hues, np.full(n, 220, np.uint8), np.full(n, 255, np.uint8)], axis=1)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0]


def draw_instances(rgb: np.ndarray, labels: np.ndarray, alpha: float = 0.45) -> np.ndarray:
    """A copy of ``rgb`` with each instance of ``labels`` tinted and outlined."""
    out = rgb.astype(np.float32).copy()
    n = int(labels.max())
    colours = instance_colours(max(n, 1))
    for k in range(1, n + 1):
        sel = labels == k
        if sel.any():
            out[sel] = (1 - alpha) * out[sel] + alpha * colours[k - 1]
    out = out.astype(np.uint8)
    for k in range(1, n + 1):
        contours, _ = cv2.findContours((labels == k).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(out, contours, -1, tuple(int(c) for c in colours[k - 1]), 1)
    return out
