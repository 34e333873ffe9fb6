"""Voting: a pixel is dynamic when enough BDFs of its query mark it."""

from __future__ import annotations

from collections.abc import Iterable

import cv2
import numpy as np

__all__ = ["VoteCounter", "vote_count", "voted_mask"]


class VoteCounter:
    """The vote count of one query frame, summed one BDF at a time.

    BDFs are added into a uint8 partial count with OpenCV's saturating add, 1.6-2.2x
    numpy's add into uint16 at 1080p (``benchmarks/components.py``), and the partial count
    goes into the uint16 total before it could reach 255 (so it never saturates): the count
    equals the plain sum.

    Parameters
    ----------
    shape : tuple of int
        (H, W) of the BDFs.
    """

    _FLUSH = 255  # a uint8 partial count of at most 255 BDFs cannot saturate

    def __init__(self, shape: tuple[int, int]):
        self.shape = tuple(shape)
        self._total = np.zeros(self.shape, np.uint16)
        self._partial = np.zeros(self.shape, np.uint8)
        self._in_partial = 0
        self.n = 0

    def add(self, bdf: np.ndarray) -> None:
        """Count one BDF: an (H, W) bool array, or uint8 of 0 and 1."""
        if bdf.shape != self.shape:
            raise ValueError(f"BDF {self.n} has shape {bdf.shape}, the first {self.shape}")
        if bdf.dtype not in (np.bool_, np.uint8):
            raise ValueError(f"a BDF is bool or 0/1 uint8, got {bdf.dtype}")
        if self._in_partial == self._FLUSH:
            self._flush()
        cv2.add(self._partial, bdf.view(np.uint8), dst=self._partial)
        self._in_partial += 1
        self.n += 1

    def _flush(self) -> None:
        np.add(self._total, self._partial, out=self._total)
        self._partial[:] = 0
        self._in_partial = 0

    @property
    def count(self) -> np.ndarray:
        """(H, W) uint16: the number of BDFs marking each pixel so far."""
        return self._total + self._partial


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
    counter = None
    for bdf in bdfs:
        if counter is None:
            counter = VoteCounter(bdf.shape)
        counter.add(bdf)
    if counter is None:
        raise ValueError("voting needs at least one BDF")
    return counter.count, counter.n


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
