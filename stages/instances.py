"""Instances: connected components of the final mask, one instance each."""

from __future__ import annotations

import cv2
import numpy as np

from ._morph import bounding_slices, check_mask

__all__ = ["label_instances"]


def label_instances(mask: np.ndarray, min_area: int = 20, *, connectivity: int = 8) -> np.ndarray:
    """Label the connected components of a mask that are large enough.

    Parameters
    ----------
    mask : (H, W) bool ndarray
        Final mask of a query frame.
    min_area : int
        Components of fewer pixels are dropped (authors' code: 20).
    connectivity : {4, 8}
        Pixel connectivity.

    Returns
    -------
    labels : (H, W) int32 ndarray
        0 for background, instances numbered 1..n in raster order of their first pixel.

    Raises
    ------
    ValueError
        If ``connectivity`` is not 4 or 8 or ``min_area`` is negative.
    """
    check_mask(mask)
    if connectivity not in (4, 8):
        raise ValueError(f"`connectivity` must be 4 or 8, got {connectivity}")
    if min_area < 0:
        raise ValueError(f"`min_area` must be >= 0, got {min_area}")
    out = np.zeros(mask.shape, np.int32)
    window = bounding_slices(mask, 1)  # components lie inside the mask's box; raster order is kept
    if window is None:
        return out
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask[window].view(np.uint8), connectivity=connectivity)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_area
    keep[0] = False
    new_ids = np.zeros(n, np.int32)
    new_ids[keep] = np.arange(1, int(keep.sum()) + 1, dtype=np.int32)
    out[window] = new_ids[labels]
    return out
