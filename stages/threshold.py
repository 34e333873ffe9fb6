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
    # OpenCV's 8-bit threshold compares with floor(t): the same decision as adf > t
    _, bdf = cv2.threshold(np.ascontiguousarray(adf), bdf_threshold(adf, k), 1, cv2.THRESH_BINARY)
    return bdf.view(bool)


def noise_level(
    frames: np.ndarray, *, band_rows: int = 64, per_channel: bool = False, return_median: bool = False
):
    """Per-pixel temporal noise of a static scene: 1.4826 x the median absolute deviation.

    The median over time is a robust background and the MAD a robust spread: a pixel that
    a moving object covers in a few frames keeps its background value, while a pixel on a
    swaying tree, flickering light or a shaking edge gets a high noise level.

    Parameters
    ----------
    frames : (N, H, W) or (N, H, W, C) uint8 ndarray
        Frames of one static camera, N >= 3.
    band_rows : int
        Rows processed at a time, which bounds the float working memory.
    per_channel : bool
        For colour frames, one level per channel instead of the largest.
    return_median : bool
        Also return the median over time, a robust background estimate.

    Returns
    -------
    sigma : (H, W) or (H, W, C) float32 ndarray
        The noise level.
    median : ndarray of the frames' shape without N, uint8
        Only with ``return_median``.

    Raises
    ------
    ValueError
        For fewer than 3 frames or another dtype than uint8.
    """
    if frames.ndim not in (3, 4) or frames.dtype != np.uint8:
        raise ValueError(f"frames must be an (N, H, W[, C]) uint8 array, got {frames.shape} {frames.dtype}")
    if frames.shape[0] < 3:
        raise ValueError(f"a noise level needs at least 3 frames, got {frames.shape[0]}")
    h = frames.shape[1]
    keep = per_channel and frames.ndim == 4
    out = np.empty(frames.shape[1:] if keep else frames.shape[1:3], np.float32)
    median = np.empty(frames.shape[1:], np.uint8)
    for r in range(0, h, band_rows):
        band = frames[:, r : r + band_rows].astype(np.float32)
        med = np.median(band, axis=0)
        mad = np.median(np.abs(band - med), axis=0)
        out[r : r + band_rows] = mad.max(axis=-1) if mad.ndim == 3 and not keep else mad
        median[r : r + band_rows] = np.round(med).astype(np.uint8)
    out *= np.float32(1.4826)
    return (out, median) if return_median else out


def noise_threshold(noise: np.ndarray, k: float = 3.0, min_level: float = 12.0) -> np.ndarray:
    """Per-pixel BDF limits ``max(min_level, k x noise)`` as uint8, for :func:`exceeds`.

    An integer difference exceeds a real limit ``x`` exactly when it exceeds ``floor(x)``,
    so the uint8 limits decide as the real ones would.

    Parameters
    ----------
    noise : (H, W) or (H, W, C) float ndarray
        From :func:`noise_level`.
    k : float
        Multiple of the noise level.
    min_level : float
        Smallest difference, in intensity levels, that counts at all (so that a
        perfectly still pixel does not flag sensor noise).

    Returns
    -------
    limit : uint8 ndarray of the shape of ``noise``
    """
    if k < 0 or min_level < 0:
        raise ValueError("`k` and `min_level` must be >= 0")
    return np.clip(np.floor(np.maximum(np.float32(min_level), np.float32(k) * noise)), 0, 255).astype(np.uint8)


def exceeds(adf: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """BDF with per-pixel limits: 1 where the ADF exceeds its limit (any channel for colour).

    Parameters
    ----------
    adf : (H, W) or (H, W, C) uint8 ndarray
    limit : uint8 ndarray of the same shape, from :func:`noise_threshold`

    Returns
    -------
    bdf : (H, W) bool ndarray
    """
    if adf.shape != limit.shape:
        raise ValueError(f"ADF {adf.shape} and limits {limit.shape} differ in shape")
    above = cv2.compare(adf, limit, cv2.CMP_GT)
    if above.ndim == 3:
        out = above[..., 0]
        for c in range(1, above.shape[2]):
            out = out | above[..., c]
        above = out
    return above.view(bool)


def adaptive_binary_difference(
    adf: np.ndarray, noise: np.ndarray, k: float = 3.0, min_level: float = 12.0
) -> np.ndarray:
    """BDF with a per-pixel threshold: 1 where the ADF exceeds ``max(min_level, k x noise)``.

    Parameters
    ----------
    adf : (H, W) or (H, W, C) uint8 ndarray
        A colour ADF kept per channel marks a pixel when any channel exceeds its threshold.
    noise : ndarray of the shape of ``adf``, float
        From :func:`noise_level`.
    k, min_level : float
        See :func:`noise_threshold`.

    Returns
    -------
    bdf : (H, W) bool ndarray

    Raises
    ------
    ValueError
        For shapes that differ or negative ``k`` or ``min_level``.

    See Also
    --------
    binary_difference : the paper's threshold, mean + k x std of the whole ADF.
    """
    if adf.shape != noise.shape:
        raise ValueError(f"ADF {adf.shape} and noise {noise.shape} differ in shape")
    return exceeds(adf, noise_threshold(noise, k, min_level))
