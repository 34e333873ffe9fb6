"""Morphological filtering: join parts of one object, drop small components."""

from __future__ import annotations

import cv2
import numpy as np

from ._morph import KernelShape, bounding_slices, check_mask, structuring_element
from ._morph import fill_holes as _fill_holes

__all__ = ["morphological_filter", "bounding_slices"]


def morphological_filter(
    mask: np.ndarray,
    kernel_size: int = 5,
    min_pixels: int = 100,
    *,
    kernel_shape: KernelShape = "rect",
    iterations: int = 1,
    fill_holes: bool = False,
    min_bbox_area: int = 0,
) -> np.ndarray:
    """Dilate, keep components with enough dynamic pixels, erode back.

    Parameters
    ----------
    mask : (H, W) bool ndarray
        Superpixel mask.
    kernel_size : int
        Odd size of the structuring element (paper: 5).
    min_pixels : int
        A dilated component is kept when it holds at least this many pixels of
        ``mask`` (the paper says "enough" and gives no number).
    kernel_shape : {'rect', 'ellipse', 'cross'}
        Structuring element (paper: a 5 x 5 square; authors' code: a 7 x 7 ellipse).
    iterations : int
        Dilation and erosion iterations (authors' code: 5).
    fill_holes : bool
        Fill holes of the dilated mask before the components are counted.
    min_bbox_area : int
        After erosion, drop components whose bounding box is smaller than this
        (authors' code: 4000); 0 keeps all.

    Returns
    -------
    mask : (H, W) bool ndarray
        The kept components after erosion; pixels of ``mask`` inside a kept
        component are never lost, since erosion after dilation is a closing.

    Raises
    ------
    ValueError
        If the kernel size is even or not positive, or a count is negative.

    References
    ----------
    Zhou et al., Section III-B, "Morphological filtering".
    """
    check_mask(mask)
    if min_pixels < 0 or min_bbox_area < 0:
        raise ValueError("`min_pixels` and `min_bbox_area` must be >= 0")
    if iterations < 1:
        raise ValueError(f"`iterations` must be >= 1, got {iterations}")
    kernel = structuring_element(kernel_size, kernel_shape)
    # Work on the mask's bounding box with room for the dilation and the erosion after it:
    # beyond that reach both are zero, so the answer is the frame's, at a fraction of the cost.
    reach = iterations * (kernel_size // 2)
    window = bounding_slices(mask, 2 * reach + 2)
    out = np.zeros_like(mask)
    if window is None:
        return out
    out[window] = _filter(mask[window].view(np.uint8), kernel, iterations, min_pixels, fill_holes, min_bbox_area)
    return out


def _filter(src, kernel, iterations, min_pixels, fill_holes, min_bbox_area) -> np.ndarray:
    dilated = cv2.dilate(src, kernel, iterations=iterations)
    if fill_holes:
        dilated = _fill_holes(dilated.view(bool)).view(np.uint8)
    n, labels = cv2.connectedComponents(dilated, connectivity=8)
    counts = np.bincount(labels.ravel(), weights=src.ravel(), minlength=n)
    keep = counts >= max(min_pixels, 1)
    keep[0] = False
    kept = keep[labels].view(np.uint8)
    closed = cv2.erode(kept, kernel, iterations=iterations) | (src & kept)
    if min_bbox_area:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
        big = stats[:, cv2.CC_STAT_WIDTH] * stats[:, cv2.CC_STAT_HEIGHT] >= min_bbox_area
        big[0] = False
        closed = big[labels].view(np.uint8)
    return closed.astype(bool)
