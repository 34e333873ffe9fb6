"""ADF: absolute difference of the query frame with another OFS frame."""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

__all__ = ["Intensity", "intensity", "absolute_difference"]

Intensity = Literal["grey", "colour"]


def intensity(frame: np.ndarray, mode: Intensity = "grey") -> np.ndarray:
    """The image the ADF is computed on.

    Parameters
    ----------
    frame : (H, W, 3) uint8 ndarray
        RGB frame.
    mode : {'grey', 'colour'}
        ``'grey'``: luma (ITU-R BT.601), the paper's "pixel intensity".
        ``'colour'``: the RGB frame itself; its ADF is the largest channel difference.

    Returns
    -------
    image : (H, W) or (H, W, 3) uint8 ndarray
    """
    _check_frame(frame, "frame")
    if mode == "grey":
        return cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
    if mode == "colour":
        return frame
    raise ValueError(f"unknown intensity mode {mode!r}; use 'grey' or 'colour'")


def absolute_difference(query: np.ndarray, other: np.ndarray, *, per_channel: bool = False) -> np.ndarray:
    """ADF of two images from :func:`intensity`.

    Parameters
    ----------
    query, other : (H, W) or (H, W, 3) uint8 ndarray
        Same shape.
    per_channel : bool
        Keep the channels of a colour ADF apart instead of taking their maximum.

    Returns
    -------
    adf : (H, W) or (H, W, 3) uint8 ndarray
        ``|query - other|``; for 3-channel input the maximum over channels unless
        ``per_channel``.

    Raises
    ------
    ValueError
        If the shapes differ or the dtype is not uint8.
    """
    if query.shape != other.shape:
        raise ValueError(f"query {query.shape} and other frame {other.shape} differ in shape")
    if query.dtype != np.uint8 or other.dtype != np.uint8:
        raise ValueError("ADF inputs must be uint8")
    adf = cv2.absdiff(query, other)
    if adf.ndim == 3 and not per_channel:
        adf = adf.max(axis=2)
    return adf


def _check_frame(frame: np.ndarray, name: str) -> None:
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"{name} must be an (H, W, 3) uint8 array, got {frame.shape} {frame.dtype}")
