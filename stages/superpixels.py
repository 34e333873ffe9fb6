"""Superpixel filling: grow the voted mask to whole SLIC superpixels."""

from __future__ import annotations

import cv2
import numpy as np
from skimage.segmentation import slic

from ._morph import KernelShape, bounding_slices, check_mask, structuring_element
from ._morph import fill_holes as _fill_holes

__all__ = ["slic_superpixels", "superpixel_mask"]


def slic_superpixels(
    frame: np.ndarray,
    n_segments: int = 400,
    compactness: float = 10.0,
    sigma: float = 1.0,
    *,
    max_num_iter: int = 10,
    scale: float = 1.0,
    region: np.ndarray | None = None,
    margin: float = 2.0,
) -> np.ndarray:
    """SLIC superpixels of a query frame, optionally faster at a reduced scale or on a region only.

    Parameters
    ----------
    frame : (H, W, 3) uint8 ndarray
        RGB query frame.
    n_segments : int
        Approximate number of superpixels over the whole frame. A count, so the
        superpixel size scales with the frame size by itself.
    compactness : float
        Balance of colour and space (scikit-image's meaning).
    sigma : float
        Gaussian smoothing before segmentation, in pixels of the full-size frame.
    max_num_iter : int
        k-means iterations.
    scale : float
        In (0, 1]: segment the frame resized by this factor and upsample the labels
        (nearest), for speed; 1 segments the frame itself.
    region : (H, W) bool ndarray, optional
        Segment only boxes around this mask's components (each grown by ``margin`` and
        merged where they overlap), with ``n_segments`` shared out by area, so that the
        superpixels keep their size. Pixels outside every box get label 0. A superpixel
        with no pixel of the region could never be dynamic, so the superpixel rule
        needs nothing else.
    margin : float
        Growth of each box, in superpixel widths (``sqrt(H * W / n_segments)``).

    Returns
    -------
    labels : (H, W) int32 ndarray
        Superpixel labels from 1 (0 outside ``region``'s boxes).

    References
    ----------
    R. Achanta et al., "SLIC Superpixels Compared to State-of-the-Art Superpixel
    Methods", TPAMI 2012.
    """
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"frame must be an (H, W, 3) uint8 array, got {frame.shape} {frame.dtype}")
    if n_segments < 1:
        raise ValueError(f"`n_segments` must be >= 1, got {n_segments}")
    if compactness <= 0:
        raise ValueError(f"`compactness` must be > 0, got {compactness}")
    if sigma < 0:
        raise ValueError(f"`sigma` must be >= 0, got {sigma}")
    if not 0 < scale <= 1:
        raise ValueError(f"`scale` must be in (0, 1], got {scale}")
    h, w = frame.shape[:2]
    if region is None:
        return _slic(frame, n_segments, compactness, sigma, max_num_iter, scale)
    if region.shape != (h, w):
        raise ValueError(f"region {region.shape} and frame {frame.shape[:2]} differ in shape")
    side = np.sqrt(h * w / n_segments)
    if margin < 0:
        raise ValueError(f"`margin` must be >= 0, got {margin}")
    margin = int(round(margin * side))
    labels = np.zeros((h, w), np.int32)
    offset = 0
    for y0, y1, x0, x1 in _boxes(region, margin):
        n = max(1, int(round(n_segments * (y1 - y0) * (x1 - x0) / (h * w))))
        part = _slic(frame[y0:y1, x0:x1], n, compactness, sigma, max_num_iter, scale)
        labels[y0:y1, x0:x1] = np.where(part > 0, part + offset, 0)
        offset += int(part.max())
    return labels


def _slic(frame, n_segments, compactness, sigma, max_num_iter, scale) -> np.ndarray:
    h, w = frame.shape[:2]
    small = frame
    if scale < 1:
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        small = cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
    labels = slic(small, n_segments=n_segments, compactness=compactness, sigma=sigma * scale,
                  max_num_iter=max_num_iter, start_label=1, channel_axis=-1).astype(np.int32, copy=False)
    if scale < 1:
        labels = cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)
    return labels


def _boxes(region: np.ndarray, margin: int) -> list[tuple[int, int, int, int]]:
    """Bounding boxes (y0, y1, x0, x1) of the region's components, grown and merged until disjoint."""
    h, w = region.shape
    window = bounding_slices(region, 0)
    if window is None:
        return []
    n, _, stats, _ = cv2.connectedComponentsWithStats(region[window].view(np.uint8), connectivity=8)
    stats[:, 0] += window[1].start
    stats[:, 1] += window[0].start
    boxes = []
    for x, y, bw, bh, _ in stats[1:]:
        boxes.append([max(0, y - margin), min(h, y + bh + margin), max(0, x - margin), min(w, x + bw + margin)])
    merged = True
    while merged:
        merged = False
        out: list[list[int]] = []
        for b in boxes:
            for o in out:
                if b[0] < o[1] and o[0] < b[1] and b[2] < o[3] and o[2] < b[3]:
                    o[:] = [min(o[0], b[0]), max(o[1], b[1]), min(o[2], b[2]), max(o[3], b[3])]
                    merged = True
                    break
            else:
                out.append(b)
        boxes = out
    return [tuple(b) for b in boxes]


def superpixel_mask(
    mask: np.ndarray,
    labels: np.ndarray,
    min_fraction: float = 0.05,
    *,
    fill_holes: bool = True,
    fill_holes_before: bool = False,
    opening_size: int = 0,
    opening_iterations: int = 1,
    opening_shape: KernelShape = "ellipse",
) -> np.ndarray:
    """Mark whole superpixels dynamic where enough of their pixels are.

    Parameters
    ----------
    mask : (H, W) bool ndarray
        Voted mask.
    labels : (H, W) int ndarray
        Superpixel labels (from :func:`slic_superpixels`), non-negative.
    min_fraction : float
        A superpixel is dynamic when more than this fraction of its pixels is
        (paper: 5 %).
    fill_holes : bool
        Fill holes inside the resulting mask (paper: yes).
    fill_holes_before : bool
        Fill holes of ``mask`` before the superpixel rule (authors' code).
    opening_size : int
        Odd size of a morphological opening applied afterwards; 0 for none
        (authors' code: 3, twice).
    opening_iterations : int
        Iterations of that opening.
    opening_shape : {'rect', 'ellipse', 'cross'}
        Its structuring element.

    Returns
    -------
    mask : (H, W) bool ndarray

    Raises
    ------
    ValueError
        If the shapes differ, ``min_fraction`` is outside [0, 1), or the opening
        size is even.

    References
    ----------
    Zhou et al., Section III-B, "Super-pixel segmentation".
    """
    check_mask(mask)
    if labels.shape != mask.shape:
        raise ValueError(f"labels {labels.shape} and mask {mask.shape} differ in shape")
    if not 0.0 <= min_fraction < 1.0:
        raise ValueError(f"`min_fraction` must be in [0, 1), got {min_fraction}")
    if fill_holes_before:
        mask = _fill_holes(mask)
    total = np.bincount(labels.ravel())
    dynamic = np.bincount(labels[mask], minlength=total.size)  # the mask is sparse: count its pixels only
    with np.errstate(divide="ignore", invalid="ignore"):
        is_dynamic = dynamic > min_fraction * total
    is_dynamic &= total > 0
    out = is_dynamic[labels]
    if fill_holes:
        out = _fill_holes(out)
    if opening_size:
        kernel = structuring_element(opening_size, opening_shape)
        out = cv2.morphologyEx(out.view(np.uint8), cv2.MORPH_OPEN, kernel, iterations=opening_iterations).astype(bool)
    return out
