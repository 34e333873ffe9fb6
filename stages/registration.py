"""Registration of a shaking "static" camera: the motion that aligns a frame to a reference."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["estimate_motion", "Registration", "apply_motion", "mask_to_frame", "IDENTITY"]

IDENTITY = np.float32([[1, 0, 0], [0, 1, 0]])


def estimate_motion(
    reference: np.ndarray,
    frame: np.ndarray,
    *,
    max_side: int = 640,
    n_features: int = 1500,
    min_inliers: int = 12,
) -> np.ndarray:
    """The similarity transform (rotation, scale, translation) that maps ``frame`` onto ``reference``.

    ORB features are matched between the frames and the transform is fitted with RANSAC,
    so that moving objects, which do not follow the camera's motion, are left out as
    outliers; a global method such as phase correlation locks onto a large moving object.

    Parameters
    ----------
    reference, frame : (H, W) uint8 ndarray
        Grey frames of one camera.
    max_side : int
        Features are found on frames downscaled to at most this longer side.
    n_features : int
        ORB features per frame.
    min_inliers : int
        Fewer RANSAC inliers than this give the identity (no reliable estimate).

    Returns
    -------
    m : (2, 3) float32 ndarray
        Affine matrix for :func:`apply_motion`, in full-size pixels.

    References
    ----------
    E. Rublee et al., "ORB: an efficient alternative to SIFT or SURF", ICCV 2011.
    """
    if reference.shape != frame.shape or reference.ndim != 2:
        raise ValueError(f"need two grey frames of one shape, got {reference.shape} and {frame.shape}")
    return Registration(reference, max_side=max_side, n_features=n_features, min_inliers=min_inliers).motion(frame)


class Registration:
    """:func:`estimate_motion` against one reference, whose features are found once.

    Parameters are those of :func:`estimate_motion`; ``motion(frame)`` gives the same
    transform as ``estimate_motion(reference, frame)``.
    """

    def __init__(self, reference: np.ndarray, *, max_side: int = 640, n_features: int = 1500,
                 min_inliers: int = 12):
        if reference.ndim != 2:
            raise ValueError(f"need a grey reference frame, got shape {reference.shape}")
        h, w = reference.shape
        self.shape, self.min_inliers = reference.shape, min_inliers
        self.scale = min(1.0, max_side / max(h, w))
        self.size = (max(8, round(w * self.scale)), max(8, round(h * self.scale)))
        self.orb = cv2.ORB_create(nfeatures=n_features, fastThreshold=7, edgeThreshold=15, patchSize=15)
        self.keypoints, self.descriptors = self.orb.detectAndCompute(self._small(reference), None)

    def _small(self, frame: np.ndarray) -> np.ndarray:
        return cv2.resize(frame, self.size, interpolation=cv2.INTER_AREA) if self.scale < 1 else frame

    def motion(self, frame: np.ndarray) -> np.ndarray:
        """The (2, 3) float32 affine that maps ``frame`` onto the reference, in full-size pixels."""
        if frame.shape != self.shape:
            raise ValueError(f"need a grey frame of the reference's shape {self.shape}, got {frame.shape}")
        ka, da = self.keypoints, self.descriptors
        kb, db = self.orb.detectAndCompute(self._small(frame), None)
        if da is None or db is None or len(ka) < self.min_inliers or len(kb) < self.min_inliers:
            return IDENTITY.copy()
        matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(db, da)
        if len(matches) < self.min_inliers:
            return IDENTITY.copy()
        src = np.float32([kb[m.queryIdx].pt for m in matches])
        dst = np.float32([ka[m.trainIdx].pt for m in matches])
        m, inliers = cv2.estimateAffinePartial2D(src, dst, method=cv2.RANSAC, ransacReprojThreshold=1.5,
                                                 maxIters=2000, confidence=0.995)
        if m is None or inliers is None or int(inliers.sum()) < self.min_inliers:
            return IDENTITY.copy()
        m = m.astype(np.float32)
        m[:, 2] /= self.scale
        return m


def motion_size(m: np.ndarray, height: int, width: int) -> float:
    """Largest displacement in pixels that ``m`` gives to a corner of the frame."""
    corners = np.float32([[0, 0, 1], [width, 0, 1], [0, height, 1], [width, height, 1]])
    moved = corners @ m.T
    return float(np.abs(moved - corners[:, :2]).max())


def apply_motion(frame: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``frame`` warped by the affine ``m``, borders filled by reflection."""
    return cv2.warpAffine(frame, m, (frame.shape[1], frame.shape[0]), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REFLECT)


def mask_to_frame(mask: np.ndarray, m: np.ndarray) -> np.ndarray:
    """A mask found on a frame warped by :func:`apply_motion` with ``m``, moved back onto the frame.

    Parameters
    ----------
    mask : (H, W) bool ndarray
        In the reference's coordinates.
    m : (2, 3) ndarray
        The frame's motion, from :func:`estimate_motion`.

    Returns
    -------
    mask : (H, W) bool ndarray
        In the frame's own coordinates (nearest neighbour; outside the reference, False).
    """
    h, w = mask.shape
    moved = cv2.warpAffine(mask.view(np.uint8), np.asarray(m, np.float32), (w, h),
                           flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT,
                           borderValue=0)
    return moved.view(bool)
