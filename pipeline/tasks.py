"""The task functions Dask runs: each reads its inputs from the store, calls a stage, writes its
result and then its record. A task never raises: it returns a :class:`StageResult`, so that a
failing clip never takes the others down.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from stages.difference import absolute_difference, intensity
from stages.instances import label_instances
from stages.morphology import bounding_slices, morphological_filter
from stages.registration import Registration, mask_to_frame, motion_size
from stages.sampling import ofs_step, sample_tfs
from stages.shadows import shadow_mask
from stages.superpixels import slic_superpixels, superpixel_mask
from stages.threshold import binary_difference, exceeds_planes, noise_level, noise_threshold
from stages.voting import VoteCounter, voted_mask

from . import store
from .errors import ClipError
from .records import Records
from .settings import (
    instance_kwargs,
    morphology_kwargs,
    shadow_kwargs,
    superpixel_kwargs,
)
from .sources import Clip, iter_ofs, source_frame_count, video_fps

MIN_SHIFT = 0.5  # pixels: a smaller estimated camera shift is noise, and is not applied


@dataclass(frozen=True)
class StageResult:
    clip: str
    stage: str
    query: int | None
    status: str  # "done", "reused", "failed", "blocked"
    seconds: float = 0.0
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.status in ("done", "reused")


@dataclass(frozen=True)
class StageTask:
    """Everything one task needs; small and picklable for process and cluster workers."""

    run_dir: str
    clip: Clip
    stage: str
    key: str
    query: int | None = None
    settings: object = None  # the MethodSettings of the run
    basis: dict | None = None  # inputs and settings behind the key, kept in the record
    force: bool = False


def _message(exc: Exception) -> str:
    """One line for a failure: the sentence of a ClipError, else the exception and where it arose."""
    if isinstance(exc, ClipError):
        return str(exc)
    last = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})"


def _one_thread() -> None:
    """Dask runs one task per core: OpenCV's own thread pool would only oversubscribe them."""
    if cv2.getNumThreads() != 1:
        cv2.setNumThreads(1)


def _guarded(task: StageTask, upstream: StageResult | None, body) -> StageResult:
    _one_thread()
    if upstream is not None and not upstream.ok:
        return StageResult(task.clip.name, task.stage, task.query, "blocked", error=upstream.error)
    records = Records(Path(task.run_dir))
    if not task.force and records.is_done(task.clip.name, task.stage, task.key, task.query):
        return StageResult(task.clip.name, task.stage, task.query, "reused")
    t0 = time.perf_counter()
    try:
        info = body(records) or {}
    except Exception as exc:  # a bad input or a bug: record it and keep the other clips going
        msg = _message(exc)
        records.write_failure(task.clip.name, task.stage, task.key, task.query, msg)
        return StageResult(task.clip.name, task.stage, task.query, "failed", time.perf_counter() - t0, msg)
    seconds = time.perf_counter() - t0
    records.write(task.clip.name, task.stage, task.key, task.query, seconds=round(seconds, 4),
                  **(task.basis or {}), **info)
    return StageResult(task.clip.name, task.stage, task.query, "done", seconds)


def run_ingest(task: StageTask, fingerprint: dict, resize) -> StageResult:
    """Decode the clip's OFS into the store and sample its TFS."""

    def body(records: Records):
        method = task.settings
        records.forget_clip(task.clip.name)
        step = ofs_step(method.ofs.every, method.ofs.fps, source_fps=video_fps(task.clip))
        run_dir = Path(task.run_dir)
        group = None
        names: list[str] = []
        indices: list[int] = []
        shifts: list[list[float] | None] = []
        unregistered: list[int] = []  # OFS indices registration found no motion for
        reference = None
        for frame in iter_ofs(task.clip, step, method.ofs.max_frames, resize):
            rgb = frame.rgb
            if method.ofs.stabilize:
                grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
                if reference is None:
                    reference = Registration(grey, max_shift=method.ofs.max_shift)  # features found once
                m = reference.estimate(grey)
                if m is None:  # too few features match: left as shot, and recorded
                    unregistered.append(len(names))
                # the frame is stored as it is and registered when read (store.ofs_frame), so that
                # images and masks stay in the source frame's own coordinates
                shifts.append([round(float(v), 4) for v in m.ravel()]
                              if m is not None and motion_size(m, *grey.shape) >= MIN_SHIFT else None)
            if group is None:
                h, w = frame.rgb.shape[:2]
                estimate = _ofs_estimate(task.clip, step, method.ofs.max_frames)
                group = store.create_clip(run_dir, task.clip.name, estimate, h, w, method.tfs.count)
                ofs = group["ofs"]
            n = len(names)
            if n >= ofs.shape[0]:
                ofs.resize((max(2 * n, n + 1), *ofs.shape[1:]))
            ofs[n] = rgb
            names.append(frame.name)
            indices.append(frame.source_index)
        if group is None:
            raise ClipError(f"clip {task.clip.name}: no decodable frame in {task.clip.path}")
        if group["ofs"].shape[0] != len(names):
            group["ofs"].resize((len(names), *group["ofs"].shape[1:]))
        try:
            tfs = sample_tfs(len(names), method.tfs.count, method=method.tfs.method, seed=method.tfs.seed,
                             start=method.tfs.start, step=method.tfs.step, margin=method.tfs.margin)
        except ValueError as exc:
            raise ClipError(f"clip {task.clip.name}: {exc}") from None
        h, w = group["ofs"].shape[1:3]
        group.attrs.update(
            {
                "source": task.clip.describe(),
                "fingerprint": fingerprint,
                "ofs_step": step,
                "ofs_motion": shifts or None,  # per OFS frame the 2x3 affine onto the first frame, or null
                "ofs_unregistered": unregistered,
                "ofs_source_indices": indices,
                "ofs_names": names,
                "tfs": [int(i) for i in tfs],
                "query_source_indices": [indices[i] for i in tfs],
                "query_names": [names[i] for i in tfs],
                "height": int(h),
                "width": int(w),
                "settings": method.model_dump(mode="json"),
            }
        )
        info = {"n_ofs": len(names), "height": int(h), "width": int(w)}
        if method.ofs.stabilize:
            info["unregistered_frames"] = len(unregistered)
        return info

    return _guarded(task, None, body)


def _ofs_estimate(clip: Clip, step: int, max_frames: int | None) -> int:
    try:
        total = source_frame_count(clip.kind, clip.path)
    except ClipError:
        total = 0
    stop = total if clip.stop is None else min(total, clip.stop) if total else clip.stop
    n = max(1, -(-(stop - clip.start) // step)) if stop else 16
    return min(n, max_frames) if max_frames else n


def _query(group, q: int) -> tuple[int, np.ndarray]:
    """OFS index and frame of query ``q``, registered to the first frame like the rest of the OFS."""
    i = group.attrs["tfs"][q]
    return i, store.ofs_frame(group, i)


def run_background(task: StageTask, upstream: StageResult) -> StageResult:
    """Per clip: the median background and per-pixel noise level of evenly spaced OFS frames."""

    def body(records: Records):
        group = store.clip_group(Path(task.run_dir), task.clip.name)
        ofs = group["ofs"]
        n_ofs = ofs.shape[0]
        pick = np.unique(np.linspace(0, n_ofs - 1, min(task.settings.ofs.noise_frames, n_ofs)).round().astype(int))
        if pick.size < 3:
            raise ClipError(f"clip {task.clip.name}: a noise level needs 3 OFS frames, the clip has {n_ofs}")
        motions = group.attrs.get("ofs_motion")
        sample = np.stack([store.ofs_frame(group, int(i), motions) for i in pick])
        method = task.settings
        colour = method.difference.intensity == "colour"
        if colour or method.shadows.enabled:  # the colour median is the shadows' background
            noise, background = noise_level(sample, per_channel=True, return_median=True,
                                            clip=method.threshold.noise_clip)
            store.write_clip_image(group, "background", background)
            if colour:
                store.write_clip_image(group, "noise", noise)
        if not colour:
            grey = np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in sample])
            store.write_clip_image(group, "noise_grey", noise_level(grey, clip=method.threshold.noise_clip))
        return {"frames": int(pick.size)}

    return _guarded(task, upstream, body)


class _QueryVote:
    """The running vote of one query frame while the OFS streams past once."""

    def __init__(self, q: int, ofs_index: int, query: np.ndarray, method, noise):
        self.q, self.ofs_index, self.query = q, ofs_index, query
        self.mode = method.difference.intensity
        self.image = intensity(query, self.mode)
        self.t = method.threshold
        self.counter = VoteCounter(query.shape[:2])
        # with the noise threshold: one uint8 limit per pixel and channel, compared plane by plane
        self.limits = None
        if noise is not None:
            self.limits = _planes(noise_threshold(noise, self.t.noise_k, self.t.min_level, self.t.max_level))
        self.planes = None if noise is None else _planes(self.image)

    @property
    def count(self) -> np.ndarray:
        return self.counter.count

    @property
    def n(self) -> int:
        return self.counter.n

    def add(self, j: int, other_image: np.ndarray, other_planes: list[np.ndarray] | None) -> None:
        """Vote with OFS frame ``j``: its :func:`intensity` image, and its planes for the noise threshold."""
        if j == self.ofs_index:
            return
        if self.limits is None:
            bdf = binary_difference(absolute_difference(self.image, other_image), self.t.k)
        else:
            bdf = exceeds_planes(self.planes, other_planes, self.limits)
        self.counter.add(bdf)


def _planes(image: np.ndarray) -> list[np.ndarray]:
    return list(cv2.split(image)) if image.ndim == 3 else [image]


def _suppress_shadows(voted: np.ndarray, query: np.ndarray, background: np.ndarray, kwargs: dict) -> None:
    """Clear the shadow pixels of a voted mask, in place.

    Only the voted pixels can change, so the test runs on their bounding box grown by half the
    texture window: every voted pixel sees the same neighbourhood as on the whole frame.
    """
    window = bounding_slices(voted, kwargs["window"] // 2 + 1)
    if window is not None:
        voted[window] &= ~shadow_mask(query[window], background[window], **kwargs)


def run_votes(tasks_: list[StageTask], upstream: StageResult) -> list[StageResult]:
    """ADF -> BDF -> vote for every query frame of a clip that needs it, in one pass over the OFS.

    Each OFS frame is read once for all queries, and memory is that of one frame plus
    one vote count per query, whatever the clip length. Each query gets its own record.
    """
    _one_thread()
    first = tasks_[0]
    name = first.clip.name
    if not upstream.ok:
        return [StageResult(name, "vote", t.query, "blocked", error=upstream.error) for t in tasks_]
    records = Records(Path(first.run_dir))
    todo = [t for t in tasks_ if t.force or not records.is_done(name, "vote", t.key, t.query)]
    results = {t.query: StageResult(name, "vote", t.query, "reused") for t in tasks_ if t not in todo}
    if todo:
        t0 = time.perf_counter()
        try:
            method = first.settings
            group = store.clip_group(Path(first.run_dir), name)
            ofs = group["ofs"]
            needs_noise = method.threshold.method == "noise"
            noise = None
            if needs_noise:
                noise = group["noise" if method.difference.intensity == "colour" else "noise_grey"][:]
            votes = []
            for t in todo:
                qi, query = _query(group, t.query)
                votes.append(_QueryVote(t.query, qi, query, method, noise))
            motions = group.attrs.get("ofs_motion")
            for j in range(ofs.shape[0]):
                other = intensity(store.ofs_frame(group, j, motions), method.difference.intensity)
                planes = _planes(other) if needs_noise else None  # split once for all the queries
                for v in votes:
                    v.add(j, other, planes)
            background = group["background"][:] if method.shadows.enabled else None
            seconds = (time.perf_counter() - t0) / len(votes)
            for t, v in zip(todo, votes):
                count = v.count
                voted = voted_mask(count, v.n, method.voting.tau_c)
                if method.shadows.enabled:
                    _suppress_shadows(voted, v.query, background, shadow_kwargs(method.shadows, method.scaling,
                                                                               *v.query.shape[:2]))
                records.forget_after(name, "vote", t.query)
                store.write_query(group, "vote", t.query, count)
                store.write_query(group, "voted", t.query, voted)
                records.write(name, "vote", t.key, t.query, seconds=round(seconds, 4), **(t.basis or {}), bdfs=v.n)
                results[t.query] = StageResult(name, "vote", t.query, "done", seconds)
        except Exception as exc:
            msg = _message(exc)
            for t in todo:
                if t.query not in results or results[t.query].status != "done":
                    records.write_failure(name, "vote", t.key, t.query, msg)
                    results[t.query] = StageResult(name, "vote", t.query, "failed", 0.0, msg)
    return [results[t.query] for t in tasks_]


def pick_query(results: list[StageResult], q: int) -> StageResult:
    return next(r for r in results if r.query == q)


def run_superpixels(task: StageTask, votes: list[StageResult]) -> StageResult:
    upstream = pick_query(votes, task.query)

    def body(records: Records):
        s = task.settings  # (superpixels, scaling)
        group = store.clip_group(Path(task.run_dir), task.clip.name)
        _, query = _query(group, task.query)
        h, w = query.shape[:2]
        voted = store.read_query(group, "voted", task.query)
        if s.superpixels.enabled:
            slic_kw, mask_kw = superpixel_kwargs(s.superpixels, s.scaling, h, w)
            region = voted if s.superpixels.region == "voted" else None
            labels = slic_superpixels(query, **slic_kw, region=region)
            grown = superpixel_mask(voted, labels, **mask_kw)
        else:  # the step is switched off: the voted mask goes on unchanged
            labels, grown = np.zeros((h, w), np.int32), voted
        records.forget_after(task.clip.name, "superpixels", task.query)
        store.write_query(group, "superpixels", task.query, labels)
        store.write_query(group, "superpixel_mask", task.query, grown)
        return {"n_superpixels": int(labels.max())}

    return _guarded(task, upstream, body)


def run_morphology(task: StageTask, upstream: StageResult) -> StageResult:
    def body(records: Records):
        s = task.settings  # (morphology, scaling)
        group = store.clip_group(Path(task.run_dir), task.clip.name)
        sp = store.read_query(group, "superpixel_mask", task.query)
        out = morphological_filter(sp, **morphology_kwargs(s.morphology, s.scaling, *sp.shape))
        records.forget_after(task.clip.name, "morphology", task.query)
        store.write_query(group, "mask", task.query, out)
        return {"dynamic_pixels": int(out.sum())}

    return _guarded(task, upstream, body)


def run_instances(task: StageTask, upstream: StageResult) -> StageResult:
    def body(records: Records):
        s = task.settings  # (instances, scaling)
        group = store.clip_group(Path(task.run_dir), task.clip.name)
        mask = store.read_query(group, "mask", task.query)
        m = store.frame_motion(group, group.attrs["tfs"][task.query])
        if m is not None:  # found on the registered query: back onto the query frame as it was shot
            mask = mask_to_frame(mask, m)
        labels = label_instances(mask, **instance_kwargs(s.instances, s.scaling, *mask.shape))
        store.write_query(group, "instances", task.query, labels)
        return {"instances": int(labels.max())}

    return _guarded(task, upstream, body)
