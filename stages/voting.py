"""Voting: a pixel is dynamic when enough BDFs of its query mark it."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

__all__ = ["vote_count", "voted_mask"]


def vote_count(bdfs: Iterable[np.ndarray]) -> tuple[np.ndarray, int]:
    """Sum the BDFs of one query frame, one at a time.

    Parameters
    ----------
    bdfs : iterable of (H, W) bool ndarray
        Any iterable, so that a generator can stream them and memory stays that of
        one frame whatever the OFS size.

    Returns
    -------
    count : (H, W) uint16 ndarray
        Number of BDFs marking each pixel.
    cardinality : int
        Number of BDFs summed.

    Raises
    ------
    ValueError
        If there is no BDF or the shapes differ.
    """
    count = None
    n = 0
    for bdf in bdfs:
        if count is None:
            count = np.zeros(bdf.shape, np.uint16)
        elif bdf.shape != count.shape:
            raise ValueError(f"BDF {n} has shape {bdf.shape}, the first {count.shape}")
        np.add(count, bdf.view(np.uint8), out=count)  # in place; OpenCV's mixed-type add is 5x slower
        n += 1
    if count is None:
        raise ValueError("voting needs at least one BDF")
    return count, n


def voted_mask(count: np.ndarray, cardinality: int, tau_c: float = 0.65) -> np.ndarray:
    """Pixels whose vote count exceeds ``tau_c`` x the number of BDFs.

    Parameters
    ----------
    count : (H, W) integer ndarray
        From :func:`vote_count`.
    cardinality : int
        Number of BDFs behind ``count``.
    tau_c : float
        Vote ratio in (0, 1] (paper: 0.65; authors' code: 0.6557).

    Returns
    -------
    mask : (H, W) bool ndarray

    References
    ----------
    Zhou et al., Section III-B, "Voting scheme".
    """
    if not 0.0 < tau_c <= 1.0:
        raise ValueError(f"`tau_c` must be in (0, 1], got {tau_c}")
    if cardinality < 1:
        raise ValueError(f"`cardinality` must be >= 1, got {cardinality}")
    return count > tau_c * cardinality
