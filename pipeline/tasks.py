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
from stages.morphology import morphological_filter
from stages.registration import apply_motion, estimate_motion, motion_size
from stages.sampling import ofs_step, sample_tfs
from stages.shadows import shadow_mask
from stages.superpixels import slic_superpixels, superpixel_mask
from stages.threshold import adaptive_binary_difference, binary_difference, noise_level
from stages.voting import vote_count, voted_mask

from . import store
from .errors import ClipError
from .records import Records
from .settings import instance_kwargs, morphology_kwargs, superpixel_kwargs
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


def _guarded(task: StageTask, upstream: StageResult | None, body) -> StageResult:
    if upstream is not None and not upstream.ok:
        return StageResult(task.clip.name, task.stage, task.query, "blocked", error=upstream.error)
    records = Records(Path(task.run_dir))
    if not task.force and records.is_done(task.clip.name, task.stage, task.key, task.query):
        return StageResult(task.clip.name, task.stage, task.query, "reused")
    t0 = time.perf_counter()
    try:
        info = body(records) or {}
    except Exception as exc:  # a bad input or a bug: record it and keep the other clips going
        if isinstance(exc, ClipError):
            msg = str(exc)
        else:
            last = traceback.extract_tb(exc.__traceback__)[-1]
            msg = f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})"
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
        reference = None
        for frame in iter_ofs(task.clip, step, method.ofs.max_frames, resize):
            rgb = frame.rgb
            if method.ofs.stabilize:
                grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
                if reference is None:
                    reference = grey
                m = estimate_motion(reference, grey)
                if motion_size(m, *grey.shape) >= MIN_SHIFT:
                    rgb = apply_motion(rgb, m)
                    shifts.append([round(float(v), 4) for v in m.ravel()])
                else:
                    shifts.append(None)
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
        n_ofs = len(names)
        if n_ofs >= 3:
            pick = np.unique(np.linspace(0, n_ofs - 1, min(method.ofs.noise_frames, n_ofs)).round().astype(int))
            sample = np.stack([group["ofs"][int(i)] for i in pick])
            noise, background = noise_level(sample, per_channel=True, return_median=True)
            store.write_clip_image(group, "noise", noise)
            store.write_clip_image(group, "background", background)
            grey = np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in sample])
            store.write_clip_image(group, "noise_grey", noise_level(grey))
        group.attrs.update(
            {
                "source": task.clip.describe(),
                "fingerprint": fingerprint,
                "ofs_step": step,
                "ofs_motion": shifts or None,  # per OFS frame the 2x3 affine applied, or null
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
        return {"n_ofs": len(names), "height": int(h), "width": int(w)}

    return _guarded(task, None, body)


def _ofs_estimate(clip: Clip, step: int, max_frames: int | None) -> int:
    try:
        total = source_frame_count(clip.kind, clip.path)
    except ClipError:
        total = 0
    stop = total if clip.stop is None else min(total, clip.stop) if total else clip.stop
    n = max(1, -(-(stop - clip.start) // step)) if stop else 16
    return min(n, max_frames) if max_frames else n


def _odd(x: float) -> int:
    n = max(3, int(round(x)))
    return n if n % 2 else n + 1


def _query(group, q: int) -> tuple[int, np.ndarray]:
    i = group.attrs["tfs"][q]
    return i, group["ofs"][i]


def run_vote(task: StageTask, upstream: StageResult) -> StageResult:
    """ADF -> BDF -> vote for one query, streaming the other OFS frames one at a time."""

    def body(records: Records):
        s = task.settings  # (difference, threshold, voting)
        group = store.clip_group(Path(task.run_dir), task.clip.name)
        qi, query = _query(group, task.query)
        ofs = group["ofs"]
        q_img = intensity(query, s.difference.intensity)
        t = s.threshold
        noise = None
        if t.method == "noise":  # per channel for colour ADFs, else the grey level's
            noise = group["noise" if q_img.ndim == 3 else "noise_grey"][:]

        def bdfs():
            for j in range(ofs.shape[0]):
                if j != qi:
                    other = intensity(ofs[j], s.difference.intensity)
                    if noise is None:
                        yield binary_difference(absolute_difference(q_img, other), t.k)
                    else:
                        adf = absolute_difference(q_img, other, per_channel=True)
                        yield adaptive_binary_difference(adf, noise, t.noise_k, t.min_level)

        count, n = vote_count(bdfs())
        voted = voted_mask(count, n, s.voting.tau_c)
        sh = s.shadows
        if sh.enabled:
            voted &= ~shadow_mask(query, group["background"][:], min_ratio=sh.min_ratio, max_ratio=sh.max_ratio,
                                  max_chroma=sh.max_chroma, min_correlation=sh.min_correlation,
                                  window=_odd(sh.window * s.scaling.factor(*query.shape[:2])))
        records.forget_after(task.clip.name, "vote", task.query)
        store.write_query(group, "vote", task.query, count)
        store.write_query(group, "voted", task.query, voted)
        return {"bdfs": n}

    return _guarded(task, upstream, body)


def run_superpixels(task: StageTask, upstream: StageResult) -> StageResult:
    def body(records: Records):
        s = task.settings  # (superpixels, scaling)
        group = store.clip_group(Path(task.run_dir), task.clip.name)
        _, query = _query(group, task.query)
        h, w = query.shape[:2]
        voted = store.read_query(group, "voted", task.query)
        if s.superpixels.enabled:
            slic_kw, mask_kw = superpixel_kwargs(s.superpixels, s.scaling, h, w)
            labels = slic_superpixels(query, **slic_kw)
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
        labels = label_instances(mask, **instance_kwargs(s.instances, s.scaling, *mask.shape))
        store.write_query(group, "instances", task.query, labels)
        return {"instances": int(labels.max())}

    return _guarded(task, upstream, body)
