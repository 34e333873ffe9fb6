"""OFS selection from a clip's frames and TFS sampling of the query frames."""

from __future__ import annotations

from typing import Literal

import numpy as np

__all__ = ["ofs_step", "sample_tfs"]


def ofs_step(
    every: int | None = None,
    fps: float | None = None,
    *,
    source_fps: float | None = None,
) -> int:
    """Step between the source frames kept in the OFS.

    Parameters
    ----------
    every : int, optional
        Keep every ``every``-th source frame.
    fps : float, optional
        Keep about ``fps`` frames per second of video instead; needs ``source_fps``.
    source_fps : float, optional
        Frame rate of the source.

    Returns
    -------
    step : int
        At least 1.

    Raises
    ------
    ValueError
        If both or neither of ``every`` and ``fps`` are given, if one is not
        positive, or if ``fps`` is given without a known ``source_fps``.
    """
    if (every is None) == (fps is None):
        raise ValueError("give exactly one of `every` and `fps`")
    if every is not None:
        if every < 1:
            raise ValueError(f"`every` must be >= 1, got {every}")
        return int(every)
    if fps <= 0:
        raise ValueError(f"`fps` must be > 0, got {fps}")
    if not source_fps or source_fps <= 0:
        raise ValueError("`fps` needs a source with a known frame rate; use `every` instead")
    return max(1, int(round(source_fps / fps)))


def sample_tfs(
    n_ofs: int,
    count: int = 5,
    *,
    method: Literal["even", "random", "stride"] = "even",
    seed: int = 0,
    start: int = 2,
    step: int = 10,
    margin: int = 2,
) -> np.ndarray:
    """Pick the query frames (the TFS) among ``n_ofs`` OFS frames.

    Parameters
    ----------
    n_ofs : int
        Number of frames in the OFS.
    count : int
        Number of query frames (the paper samples 5).
    method : {'even', 'random', 'stride'}
        ``'even'``: the centres of ``count`` equal parts of the OFS.
        ``'random'``: ``count`` distinct frames drawn with ``seed``.
        ``'stride'``: ``start, start + step, ...`` below ``n_ofs - margin``, as in
        the authors' code (``idx[2:N-2:10]``), at most ``count`` of them.
    seed : int
        Seed of the ``'random'`` method.
    start, step, margin : int
        Parameters of the ``'stride'`` method.

    Returns
    -------
    indices : (count,) int64 ndarray
        Sorted OFS indices, no index twice.

    Raises
    ------
    ValueError
        If the OFS has fewer than ``count + 1`` frames (a query needs at least
        one other frame), or if the stride gives fewer than ``count`` frames.
    """
    if count < 1:
        raise ValueError(f"`count` must be >= 1, got {count}")
    if n_ofs < count + 1:
        raise ValueError(
            f"the OFS has {n_ofs} frames but the TFS needs {count} queries plus at least one other frame"
        )
    if method == "even":
        idx = ((np.arange(count) + 0.5) * n_ofs / count).astype(np.int64)
    elif method == "random":
        rng = np.random.default_rng(seed)
        idx = np.sort(rng.choice(n_ofs, size=count, replace=False)).astype(np.int64)
    elif method == "stride":
        if step < 1 or start < 0:
            raise ValueError("`stride` sampling needs start >= 0 and step >= 1")
        idx = np.arange(start, n_ofs - margin, step, dtype=np.int64)[:count]
        if idx.size < count:
            raise ValueError(
                f"stride sampling (start {start}, step {step}) gives {idx.size} of {count} queries "
                f"in an OFS of {n_ofs} frames"
            )
    else:
        raise ValueError(f"unknown TFS method {method!r}; use 'even', 'random' or 'stride'")
    return idx
