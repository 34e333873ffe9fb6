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
    n_levels: int = 3,
    max_shift: float = 0.05,
    min_inliers: int = 12,
) -> np.ndarray:
    """The similarity transform (rotation, scale, translation) that maps ``frame`` onto ``reference``.

    ORB features are matched between the frames and the transform is fitted with RANSAC,
    so that moving objects, which do not follow the camera's motion, are left out as
    outliers; a global method such as phase correlation locks onto a large moving object.

    A static camera moves little: a feature is matched only with the features of the other
    frame within ``max_shift`` of its position (mutual nearest neighbours in Hamming
    distance), which leaves out most wrong matches before RANSAC, and few pyramid levels
    are searched (the scale does not change), whose keypoints have finer positions. A
    larger motion is not searched: a frame whose features close by give too few inliers
    gets the identity. A large textured object can still win RANSAC, but its wrong
    motion is then at most ``max_shift``; the all-pairs matching of ``max_shift=0`` can
    follow a passing vehicle anywhere.

    Parameters
    ----------
    reference, frame : (H, W) uint8 ndarray
        Grey frames of one camera.
    max_side : int
        Features are found on frames downscaled to at most this longer side.
    n_features : int
        ORB features per frame.
    n_levels : int
        ORB pyramid levels (scale factor 1.2 between levels).
    max_shift : float
        Largest displacement of a feature searched, as a fraction of the frame's longer
        side; 0 matches every feature with every other.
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
    return Registration(reference, max_side=max_side, n_features=n_features, n_levels=n_levels,
                        max_shift=max_shift, min_inliers=min_inliers).motion(frame)


class Registration:
    """:func:`estimate_motion` against one reference, whose features are found once.

    Parameters are those of :func:`estimate_motion`; ``motion(frame)`` gives the same
    transform as ``estimate_motion(reference, frame)``.
    """

    def __init__(self, reference: np.ndarray, *, max_side: int = 640, n_features: int = 1500,
                 n_levels: int = 3, max_shift: float = 0.05, min_inliers: int = 12):
        if reference.ndim != 2:
            raise ValueError(f"need a grey reference frame, got shape {reference.shape}")
        if n_levels < 1 or not 0 <= max_shift <= 1:
            raise ValueError(f"need n_levels >= 1 and max_shift in [0, 1], got {n_levels} and {max_shift}")
        h, w = reference.shape
        self.shape, self.min_inliers = reference.shape, min_inliers
        self.scale = min(1.0, max_side / max(h, w))
        self.size = (max(8, round(w * self.scale)), max(8, round(h * self.scale)))
        self.radius = max_shift * max(self.size)  # in pixels of the downscaled frames
        self.orb = cv2.ORB_create(nfeatures=n_features, nlevels=n_levels, fastThreshold=7, edgeThreshold=15,
                                  patchSize=15)
        self.keypoints, self.descriptors = self.orb.detectAndCompute(self._small(reference), None)
        self.points = np.float32([k.pt for k in self.keypoints]).reshape(-1, 2)

    def _small(self, frame: np.ndarray) -> np.ndarray:
        return cv2.resize(frame, self.size, interpolation=cv2.INTER_AREA) if self.scale < 1 else frame

    def motion(self, frame: np.ndarray) -> np.ndarray:
        """The (2, 3) float32 affine that maps ``frame`` onto the reference, in full-size pixels.

        The identity where no reliable estimate is found (see :meth:`estimate`).
        """
        m = self.estimate(frame)
        return IDENTITY.copy() if m is None else m

    def estimate(self, frame: np.ndarray) -> np.ndarray | None:
        """:meth:`motion`, or None where too few features match (a flat frame, a larger motion)."""
        if frame.shape != self.shape:
            raise ValueError(f"need a grey frame of the reference's shape {self.shape}, got {frame.shape}")
        ka, da = self.keypoints, self.descriptors
        kb, db = self.orb.detectAndCompute(self._small(frame), None)
        if da is None or db is None or len(ka) < self.min_inliers or len(kb) < self.min_inliers:
            return None
        points = np.float32([k.pt for k in kb]).reshape(-1, 2)
        if self.radius > 0:
            m = self._fit(points, *_mutual_matches(points, db, self.points, da, self.radius))
        else:  # every pair, cross-checked
            matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(db, da)
            m = self._fit(points, np.int32([x.queryIdx for x in matches]), np.int32([x.trainIdx for x in matches]))
        if m is not None:
            m[:, 2] /= self.scale
        return m

    def _fit(self, points: np.ndarray, idx: np.ndarray, ref_idx: np.ndarray) -> np.ndarray | None:
        """RANSAC similarity of the matched points (downscaled pixels), or None with too few inliers."""
        if len(idx) < self.min_inliers:
            return None
        m, inliers = cv2.estimateAffinePartial2D(points[idx], self.points[ref_idx], method=cv2.RANSAC,
                                                 ransacReprojThreshold=1.5, maxIters=2000, confidence=0.995)
        if m is None or inliers is None or int(inliers.sum()) < self.min_inliers:
            return None
        return m.astype(np.float32)


def _near_pairs(a: np.ndarray, b: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices (into ``a``, into ``b``) of the points less than ``radius`` apart in x and in y.

    Points of ``b`` are bucketed in square cells of side ``radius`` and sorted by cell
    (column, then row), so that for each point of ``a`` the 3 cells of one neighbouring
    column are one run of the sorted points: three searches per point in all.
    """
    rows = 1 << 20
    cell_b = np.floor(b / radius).astype(np.int64)
    key_b = cell_b[:, 0] * rows + cell_b[:, 1]
    order = np.argsort(key_b, kind="stable")
    sorted_keys = key_b[order]
    cell_a = np.floor(a / radius).astype(np.int64)
    idx_a, idx_b = [], []
    for dx in (-1, 0, 1):
        column = (cell_a[:, 0] + dx) * rows + cell_a[:, 1]
        lo = np.searchsorted(sorted_keys, column - 1, "left")
        hi = np.searchsorted(sorted_keys, column + 1, "right")
        counts = hi - lo
        starts = np.repeat(lo - (np.cumsum(counts) - counts), counts)  # lo[i] - (pairs before point i)
        idx_a.append(np.repeat(np.arange(len(a)), counts))
        idx_b.append(order[starts + np.arange(counts.sum())])
    ia, ib = np.concatenate(idx_a), np.concatenate(idx_b)
    close = np.abs(a[ia, 0] - b[ib, 0]) < radius
    close &= np.abs(a[ia, 1] - b[ib, 1]) < radius
    return ia[close], ib[close]


def _mutual_matches(points_a: np.ndarray, desc_a: np.ndarray, points_b: np.ndarray, desc_b: np.ndarray,
                    radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices (into a, into b) of the pairs within ``radius`` that are each other's nearest in Hamming distance.

    Ties go to the lower index. Only the pairs close by are compared, so the cost grows with
    their number rather than with the product of the feature counts.
    """
    ia, ib = _near_pairs(points_a, points_b, radius)
    if ia.size == 0:
        return ia.astype(np.int32), ib.astype(np.int32)
    words = np.uint64 if desc_a.shape[1] % 8 == 0 else np.uint8  # ORB's 32 bytes: 4 words a descriptor
    wa, wb = np.ascontiguousarray(desc_a).view(words), np.ascontiguousarray(desc_b).view(words)
    distance = np.bitwise_count(np.bitwise_xor(wa[ia], wb[ib])).sum(axis=1, dtype=np.int64)
    scale = max(len(points_a), len(points_b)) + 1
    best_for_a = np.full(len(points_a), np.iinfo(np.int64).max)
    np.minimum.at(best_for_a, ia, distance * scale + ib)
    best_for_b = np.full(len(points_b), np.iinfo(np.int64).max)
    np.minimum.at(best_for_b, ib, distance * scale + ia)
    keep = (best_for_a[ia] == distance * scale + ib) & (best_for_b[ib] == distance * scale + ia)
    return ia[keep].astype(np.int32), ib[keep].astype(np.int32)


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
