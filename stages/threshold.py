"""BDF: an ADF thresholded at its own mean + k x standard deviation."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

__all__ = [
    "bdf_threshold",
    "binary_difference",
    "noise_level",
    "noise_threshold",
    "exceeds",
    "exceeds_planes",
    "adaptive_binary_difference",
]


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
    frames: np.ndarray,
    *,
    band_rows: int = 64,
    per_channel: bool = False,
    return_median: bool = False,
    clip: float = 0.0,
    iterations: int = 3,
):
    """Per-pixel temporal noise of a static scene: 1.4826 x the median absolute deviation.

    The median over time is a robust background and the MAD a robust spread: a pixel that
    a moving object covers in a few frames keeps its background value, while a pixel on a
    swaying tree, flickering light or a shaking edge gets a high noise level.

    The MAD alone still grows with traffic: where objects cover 30 % of the frames it is
    1.6 times the noise, at 45 % 2.5 times, so busy lanes get thresholds that miss the
    objects on them. With ``clip`` the deviations beyond ``clip`` x the current level are
    left out and the MAD of the rest taken, ``iterations`` times (sigma clipping); a tree
    keeps its wide, continuous spread, passing objects drop out.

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
    clip : float
        0 for the plain MAD; else the clipping multiple (3 is usual).
    iterations : int
        Clipping rounds.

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
    if clip < 0 or iterations < 1:
        raise ValueError(f"need clip >= 0 and iterations >= 1, got {clip} and {iterations}")
    keep = per_channel and frames.ndim == 4
    frames = np.ascontiguousarray(frames)
    n = frames.shape[0]
    network = _sorting_network(n)
    lo, hi = (n - 1) // 2, n // 2
    spread = np.empty(frames.shape[1:], np.float32)
    median = np.empty(frames.shape[1:], np.uint8)
    for r in range(0, frames.shape[1], band_rows):
        band = [f[r : r + band_rows] for f in frames]
        ordered = _sort(band, network)  # uint8 min/max: a few hundred fast passes, no float
        if n % 2:  # an odd count: the median is one of the values, deviations fit uint8
            scale, med_s, values = 1, ordered[lo], band
        else:  # an even count: twice the values in int16 keep the half-level median exact
            scale, med_s = 2, ordered[lo].astype(np.int16) + ordered[hi]
            values = [2 * f.astype(np.int16) for f in band]
        dev = _sort([cv2.absdiff(v, med_s) for v in values], network)
        mad_s = (dev[lo].astype(np.float32) + dev[hi]) / 2
        if clip:
            mad_s = _clip_mad(np.stack(dev), mad_s, scale, clip, iterations)
        spread[r : r + band_rows] = mad_s / scale
        median[r : r + band_rows] = np.round(med_s / scale)
    if spread.ndim == 3 and not keep:
        spread = spread.max(axis=-1)
    spread *= np.float32(1.4826)
    return (spread, median) if return_median else spread


def _sorting_network(n: int) -> list[tuple[int, int]]:
    """Comparators (i, j), i < j, of Batcher's odd-even merge sort for ``n`` inputs.

    Built for the next power of two; a comparator that reaches past ``n`` only ever meets
    the padding (larger than any input) and is left out.
    """
    size = 1 << max(0, (n - 1).bit_length())
    pairs = []
    p = 1
    while p < size:
        k = p
        while k >= 1:
            for j in range(k % p, size - k, 2 * k):
                for i in range(min(k, size - j - k)):
                    if (i + j) // (2 * p) == (i + j + k) // (2 * p) and i + j + k < n:
                        pairs.append((i + j, i + j + k))
            k //= 2
        p *= 2
    return pairs


def _sort(arrays: list[np.ndarray], network) -> list[np.ndarray]:
    """Element-wise sort of equally shaped arrays: ``out[k]`` holds each element's k-th smallest value."""
    out = list(arrays)
    for i, j in network:
        out[i], out[j] = cv2.min(out[i], out[j]), cv2.max(out[i], out[j])
    return out


def _clip_mad(dev: np.ndarray, mad: np.ndarray, scale: int, clip: float, iterations: int) -> np.ndarray:
    """The MAD of the deviations within ``clip`` x 1.4826 x the previous MAD, ``iterations`` times.

    ``dev`` holds the deviations times ``scale``, sorted along axis 0, so the deviations kept
    are a prefix of it; ``mad`` and the result are at that scale too. At least half a level
    is allowed, so that a pixel whose frames are all equal still leaves its outliers out.
    """
    n = dev.shape[0]
    flat = dev.reshape(n, -1)
    column = np.arange(flat.shape[1])
    for _ in range(iterations):
        limit = np.float32(clip * 1.4826 * scale) * np.maximum(mad / scale, np.float32(0.5))
        # integer deviations within a real limit are those within its floor: compare in their dtype
        limit = np.minimum(np.floor(limit), np.iinfo(dev.dtype).max).astype(dev.dtype)
        inside = np.zeros(limit.shape, np.int16)
        for d in dev:  # frame by frame: many times faster than a comparison of the whole stack
            inside += d <= limit
        inside = np.maximum(inside, 1).ravel()
        lo, hi = flat[(inside - 1) // 2, column], flat[inside // 2, column]
        mad = ((lo.astype(np.float32) + hi) / 2).reshape(limit.shape)
    return mad


def noise_threshold(noise: np.ndarray, k: float = 3.0, min_level: float = 12.0, max_level: float = 255.0) -> np.ndarray:
    """Per-pixel BDF limits ``min(max_level, max(min_level, k x noise))`` as uint8, for :func:`exceeds`.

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
    max_level : float
        Largest limit: a difference above it always counts. Where objects cover a pixel
        in most OFS frames (a queue of cars), the "noise" is the spread of the objects
        and ``k x noise`` can pass 255, a limit nothing exceeds: the pixel could never be
        dynamic. 255 keeps such limits.

    Returns
    -------
    limit : uint8 ndarray of the shape of ``noise``
    """
    if k < 0 or not 0 <= min_level <= max_level:
        raise ValueError(f"need k >= 0 and 0 <= min_level <= max_level, got {k}, {min_level}, {max_level}")
    limit = np.minimum(np.float32(max_level), np.maximum(np.float32(min_level), np.float32(k) * noise))
    return np.clip(np.floor(limit), 0, 255).astype(np.uint8)


def exceeds(adf: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """BDF with per-pixel limits: 1 where the ADF exceeds its limit (any channel for colour).

    Parameters
    ----------
    adf : (H, W) or (H, W, C) uint8 ndarray
    limit : uint8 ndarray of the same shape, from :func:`noise_threshold`

    Returns
    -------
    bdf : (H, W) bool ndarray
        Its bytes are 0 and 1, so that ``bdf.view(np.uint8)`` counts.
    """
    if adf.shape != limit.shape:
        raise ValueError(f"ADF {adf.shape} and limits {limit.shape} differ in shape")
    if adf.dtype != np.uint8 or limit.dtype != np.uint8:
        raise ValueError("the ADF and its limits must be uint8")
    above = cv2.compare(adf, limit, cv2.CMP_GT)  # 255 where above
    if above.ndim == 3:
        out = above[..., 0] | above[..., 1]
        for c in range(2, above.shape[2]):
            out |= above[..., c]
        above = out
    return np.bitwise_and(above, 1, out=above).view(bool)


def exceeds_planes(
    query: Sequence[np.ndarray], other: Sequence[np.ndarray], limit: Sequence[np.ndarray]
) -> np.ndarray:
    """BDF with per-pixel limits from image planes: the ADF, its test and "any channel" at once.

    Equal to ``exceeds(absolute_difference(q, o, per_channel=True), limit)`` for the frames
    whose channels are the planes (:func:`cv2.split`), and 1.5x as fast at 1080p
    (``benchmarks/components.py``): every operation is a 2-D OpenCV pass, and a frame split
    once serves all the queries it is compared with.

    Parameters
    ----------
    query, other : sequence of (H, W) uint8 ndarray
        The channels of the two images (one plane for grey).
    limit : sequence of (H, W) uint8 ndarray
        Per-channel limits, from :func:`noise_threshold`.

    Returns
    -------
    bdf : (H, W) bool ndarray
        1 where any channel's difference exceeds its limit; the bytes are 0 and 1.
    """
    if not len(query) == len(other) == len(limit):
        raise ValueError(f"{len(query)} query, {len(other)} other and {len(limit)} limit planes: give as many of each")
    for q, o in zip(query, other):
        if q.shape != o.shape or q.dtype != np.uint8 or o.dtype != np.uint8:
            raise ValueError("the query's and the other frame's planes must be uint8 arrays of one shape")
    return _any_above([cv2.absdiff(q, o) for q, o in zip(query, other)], limit)


def _any_above(adfs: Sequence[np.ndarray], limits: Sequence[np.ndarray]) -> np.ndarray:
    """0/1 where any ADF plane exceeds its limit plane."""
    if not adfs or len(adfs) != len(limits):
        raise ValueError("the ADF and the limits need the same number of planes, at least one")
    if any(a.shape != adfs[0].shape or a.shape != b.shape or b.dtype != np.uint8 for a, b in zip(adfs, limits)):
        raise ValueError("ADF and limit planes must have one (H, W) shape, limits uint8")
    # |q - o| - limit saturates at 0: positive exactly where the difference exceeds the limit
    out = cv2.subtract(adfs[0], limits[0])
    for adf, lim in zip(adfs[1:], limits[1:]):
        cv2.max(out, cv2.subtract(adf, lim), dst=out)
    cv2.min(out, 1, dst=out)
    return out.view(bool)


def adaptive_binary_difference(
    adf: np.ndarray, noise: np.ndarray, k: float = 3.0, min_level: float = 12.0, max_level: float = 255.0
) -> np.ndarray:
    """BDF with a per-pixel threshold: 1 where the ADF exceeds ``min(max_level, max(min_level, k x noise))``.

    Parameters
    ----------
    adf : (H, W) or (H, W, C) uint8 ndarray
        A colour ADF kept per channel marks a pixel when any channel exceeds its threshold.
    noise : ndarray of the shape of ``adf``, float
        From :func:`noise_level`.
    k, min_level, max_level : float
        See :func:`noise_threshold`.

    Returns
    -------
    bdf : (H, W) bool ndarray

    Raises
    ------
    ValueError
        For shapes that differ, negative ``k`` or levels out of order.

    See Also
    --------
    binary_difference : the paper's threshold, mean + k x std of the whole ADF.
    """
    if adf.shape != noise.shape:
        raise ValueError(f"ADF {adf.shape} and noise {noise.shape} differ in shape")
    return exceeds(adf, noise_threshold(noise, k, min_level, max_level))
