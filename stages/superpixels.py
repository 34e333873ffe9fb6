"""Superpixel filling: grow the voted mask to whole SLIC superpixels."""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage as ndi
from skimage.segmentation import slic

from ._morph import KernelShape, check_mask, structuring_element

__all__ = ["slic_superpixels", "superpixel_mask"]


def slic_superpixels(
    frame: np.ndarray,
    n_segments: int = 400,
    compactness: float = 10.0,
    sigma: float = 1.0,
    *,
    max_num_iter: int = 10,
) -> np.ndarray:
    """SLIC superpixels of a query frame.

    Parameters
    ----------
    frame : (H, W, 3) uint8 ndarray
        RGB query frame.
    n_segments : int
        Approximate number of superpixels. A count, so the superpixel size
        scales with the frame size by itself.
    compactness : float
        Balance of colour and space (scikit-image's meaning).
    sigma : float
        Gaussian smoothing before segmentation, in pixels.
    max_num_iter : int
        k-means iterations.

    Returns
    -------
    labels : (H, W) int32 ndarray
        Superpixel labels from 1.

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
    labels = slic(
        frame,
        n_segments=n_segments,
        compactness=compactness,
        sigma=sigma,
        max_num_iter=max_num_iter,
        start_label=1,
        channel_axis=-1,
    )
    return labels.astype(np.int32, copy=False)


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
        mask = ndi.binary_fill_holes(mask)
    flat = labels.ravel()
    total = np.bincount(flat)
    dynamic = np.bincount(flat, weights=mask.ravel(), minlength=total.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        is_dynamic = dynamic > min_fraction * total
    is_dynamic &= total > 0
    out = is_dynamic[labels]
    if fill_holes:
        out = ndi.binary_fill_holes(out)
    if opening_size:
        kernel = structuring_element(opening_size, opening_shape)
        out = cv2.morphologyEx(out.view(np.uint8), cv2.MORPH_OPEN, kernel, iterations=opening_iterations).astype(bool)
    return out
