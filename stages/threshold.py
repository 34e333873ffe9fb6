"""BDF: an ADF thresholded at its own mean + k x standard deviation."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["bdf_threshold", "binary_difference"]


def bdf_threshold(adf: np.ndarray, k: float = 1.0) -> float:
    """The threshold ``mu_p + k * sigma_p`` of one ADF.

    Parameters
    ----------
    adf : (H, W) uint8 ndarray
    k : float
        Multiple of the standard deviation (paper: 1, authors' code: 2).

    Returns
    -------
    threshold : float
    """
    if k < 0:
        raise ValueError(f"`k` must be >= 0, got {k}")
    if adf.ndim != 2:
        raise ValueError(f"an ADF is a 2-D array, got shape {adf.shape}")
    mean, std = cv2.meanStdDev(adf)
    return float(mean[0, 0] + k * std[0, 0])


def binary_difference(adf: np.ndarray, k: float = 1.0) -> np.ndarray:
    """BDF: 1 where the ADF exceeds its own mean + ``k`` x std.

    Parameters
    ----------
    adf : (H, W) uint8 ndarray
        An absolute difference frame.
    k : float
        Multiple of the standard deviation.

    Returns
    -------
    bdf : (H, W) bool ndarray

    Raises
    ------
    ValueError
        If ``k`` is negative or ``adf`` is not 2-D.

    References
    ----------
    Zhou et al., Section III-B, "Thresholding".
    """
    return adf > bdf_threshold(adf, k)
