"""Structuring elements shared by the superpixel and morphology steps."""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

KernelShape = Literal["rect", "ellipse", "cross"]
_SHAPES = {"rect": cv2.MORPH_RECT, "ellipse": cv2.MORPH_ELLIPSE, "cross": cv2.MORPH_CROSS}


def structuring_element(size: int, shape: KernelShape = "rect") -> np.ndarray:
    """A ``size`` x ``size`` uint8 structuring element; ``size`` must be odd and positive."""
    if size < 1 or size % 2 == 0:
        raise ValueError(f"kernel size must be odd and positive, got {size}")
    if shape not in _SHAPES:
        raise ValueError(f"unknown kernel shape {shape!r}; use one of {sorted(_SHAPES)}")
    return cv2.getStructuringElement(_SHAPES[shape], (size, size))


def check_mask(mask: np.ndarray, name: str = "mask") -> None:
    if mask.ndim != 2 or mask.dtype != bool:
        raise ValueError(f"{name} must be a 2-D bool array, got {mask.shape} {mask.dtype}")


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """Fill the holes of a bool mask: background not 4-connected to the border.

    Gives what ``scipy.ndimage.binary_fill_holes`` gives, by one flood fill from the border
    of a padded copy, which is many times faster on large frames.
    """
    h, w = mask.shape
    padded = np.zeros((h + 2, w + 2), np.uint8)
    padded[1:-1, 1:-1] = mask
    flood_mask = np.zeros((h + 4, w + 4), np.uint8)
    cv2.floodFill(padded, flood_mask, (0, 0), 2, flags=4)
    return padded[1:-1, 1:-1] != 2


def bounding_slices(mask: np.ndarray, pad: int) -> tuple[slice, slice] | None:
    """Slices of the mask's bounding box grown by ``pad`` pixels (clipped to the frame); None if empty.

    Steps whose reach is bounded (a dilation, a component's extent) give the same answer on
    this window as on the frame, and a dynamic mask covers a small part of a frame.
    """
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask[rows[0]:rows[-1] + 1].any(axis=0))
    h, w = mask.shape
    return (slice(max(0, rows[0] - pad), min(h, rows[-1] + 1 + pad)),
            slice(max(0, cols[0] - pad), min(w, cols[-1] + 1 + pad)))
