"""Shadow suppression: pixels of the query that are the background, only darker."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["shadow_mask"]


def _local_correlation(a: np.ndarray, b: np.ndarray, window: int) -> np.ndarray:
    w = (window, window)
    ma, mb = cv2.blur(a, w), cv2.blur(b, w)
    cov = cv2.blur(a * b, w) - ma * mb
    va = cv2.blur(a * a, w) - ma * ma
    vb = cv2.blur(b * b, w) - mb * mb
    return cov / np.sqrt(np.maximum(va * vb, 1e-6))


def shadow_mask(
    query: np.ndarray,
    background: np.ndarray,
    *,
    min_ratio: float = 0.4,
    max_ratio: float = 0.9,
    max_chroma: float = 0.1,
    min_correlation: float = 0.3,
    window: int = 7,
) -> np.ndarray:
    """Where the query shows the background in shadow.

    A cast shadow darkens the background by a factor and keeps its colour and its
    texture; an object changes at least one of them. A pixel is shadow when its
    brightness is ``min_ratio`` to ``max_ratio`` of the background's, its normalised
    colour (r, g, b over their sum) moved by less than ``max_chroma``, and the
    background's texture in a ``window`` x ``window`` neighbourhood is still there
    (correlation of the grey values at least ``min_correlation``).

    Parameters
    ----------
    query, background : (H, W, 3) uint8 ndarray
        The query frame and a background estimate (for instance the median of the OFS).
    min_ratio, max_ratio : float
        Brightness ratio of a shadow, 0 < min_ratio < max_ratio <= 1.
    max_chroma : float
        Largest L1 change of normalised colour.
    min_correlation : float
        Smallest local correlation of the grey values with the background, in [-1, 1].
    window : int
        Odd window size of that correlation, in pixels.

    Returns
    -------
    shadow : (H, W) bool ndarray

    References
    ----------
    A. Prati et al., "Detecting moving shadows: algorithms and evaluation", TPAMI 2003.
    """
    if query.shape != background.shape or query.ndim != 3 or query.shape[2] != 3:
        raise ValueError(f"need two (H, W, 3) frames of one shape, got {query.shape} and {background.shape}")
    if not 0 < min_ratio < max_ratio <= 1:
        raise ValueError(f"need 0 < min_ratio < max_ratio <= 1, got {min_ratio}, {max_ratio}")
    if window < 3 or window % 2 == 0:
        raise ValueError(f"`window` must be odd and >= 3, got {window}")
    # per channel plane: contiguous 2-D passes, 3x numpy's reductions over the colour axis, and
    # the same float32 operations in the same order, so the same answer
    q = [p.astype(np.float32) for p in cv2.split(query)]
    b = [p.astype(np.float32) for p in cv2.split(background)]
    sq, sb = q[0] + q[1] + q[2] + 1.0, b[0] + b[1] + b[2] + 1.0
    ratio = sq / sb
    chroma = np.abs(q[0] / sq - b[0] / sb)
    for qc, bc in zip(q[1:], b[1:]):
        chroma += np.abs(qc / sq - bc / sb)
    texture = _local_correlation(sq, sb, window)
    return (ratio >= min_ratio) & (ratio <= max_ratio) & (chroma < max_chroma) & (texture >= min_correlation)
