"""One Dask graph over all clips and all their query frames.

Task keys carry content tokens (``vote-<clip>-q002-<token>``): the same workflow gives
the same keys, and the same key means the same result, which is what resuming relies on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from dask.base import tokenize
from dask.delayed import Delayed, delayed

from . import tasks
from .records import stage_key
from .settings import MethodSettings
from .sources import Clip

# the sections of the method settings each stage depends on
STAGE_SECTIONS = {
    "ingest": ("ofs", "tfs"),
    "background": (),
    "vote": ("difference", "threshold", "voting", "shadows", "scaling"),
    "superpixels": ("superpixels", "scaling"),
    "morphology": ("morphology", "scaling"),
    "instances": ("instances", "scaling"),
}
_RUNNERS = {  # the per-query stages after the vote, in order
    "superpixels": tasks.run_superpixels,
    "morphology": tasks.run_morphology,
    "instances": tasks.run_instances,
}


def needs_background(method: MethodSettings) -> bool:
    """Whether the vote uses the clip's noise level or median background."""
    return method.threshold.method == "noise" or method.shadows.enabled


def stage_settings(method: MethodSettings, stage: str) -> dict:
    return {s: getattr(method, s).model_dump(mode="json") for s in STAGE_SECTIONS[stage]}


@dataclass(frozen=True)
class StagePlan:
    """What one result is computed from: its key, the keys of its inputs and its settings."""

    key: str
    inputs: list
    settings: dict

    @property
    def basis(self) -> dict:
        return {"inputs": self.inputs, "settings": self.settings}


@dataclass
class ClipPlan:
    """The plan of every stage of one clip, known before anything runs."""

    clip: Clip
    stages: dict[tuple[str, int | None], StagePlan] = field(default_factory=dict)

    def key(self, stage: str, q: int | None = None) -> str:
        return self.stages[(stage, q)].key


def _plan(stage: str, inputs: list, settings: dict) -> StagePlan:
    return StagePlan(stage_key(stage, inputs, settings), inputs, settings)


def plan_clip(clip: Clip, method: MethodSettings, fingerprint: dict, resize) -> ClipPlan:
    plan = ClipPlan(clip)
    ingest_settings = {
        **stage_settings(method, "ingest"),
        "range": [clip.start, clip.stop],
        "resize": resize.model_dump(mode="json") if resize else None,
    }
    ingest = _plan("ingest", [f"source:{fingerprint['blake2b']}"], ingest_settings)
    plan.stages[("ingest", None)] = ingest
    vote_inputs = [ingest.key]
    if needs_background(method):
        background = _plan("background", [ingest.key], {"noise_frames": method.ofs.noise_frames,
                                                        "intensity": method.difference.intensity,
                                                        "shadows": method.shadows.enabled,
                                                        "noise_clip": method.threshold.noise_clip})
        plan.stages[("background", None)] = background
        vote_inputs = [background.key, ingest.key]
    for q in range(method.tfs.count):
        prev = _plan("vote", [*vote_inputs, f"query:{q}"], stage_settings(method, "vote"))
        plan.stages[("vote", q)] = prev
        for stage in _RUNNERS:
            prev = _plan(stage, [prev.key, f"query:{q}"], stage_settings(method, stage))
            plan.stages[(stage, q)] = prev
    return plan


def build_graph(run_dir: Path, plans: list[ClipPlan], method: MethodSettings, fingerprints: dict, resize,
                force: bool = False) -> list[Delayed]:
    """Delayed results of every stage task of every clip, in dependency order."""
    out: list[Delayed] = []
    for plan in plans:
        clip = plan.clip

        def task(stage, q=None, plan=plan):
            sp = plan.stages[(stage, q)]
            return tasks.StageTask(str(run_dir), plan.clip, stage, sp.key, q, method, sp.basis, force)

        def name(stage, q=None, plan=plan):
            token = plan.key(stage, q).split("-")[-1]
            return f"{stage}-{plan.clip.name}" + (f"-q{q:03d}" if q is not None else "") + f"-{token}"

        upstream = delayed(tasks.run_ingest, pure=True)(
            task("ingest"), fingerprints[clip.name], resize, dask_key_name=name("ingest"))
        out.append(upstream)
        if ("background", None) in plan.stages:
            upstream = delayed(tasks.run_background, pure=True)(task("background"), upstream,
                                                                dask_key_name=name("background"))
            out.append(upstream)
        queries = range(method.tfs.count)
        votes = delayed(tasks.run_votes, pure=True)(
            [task("vote", q) for q in queries], upstream,
            dask_key_name=f"vote-{clip.name}-{tokenize([plan.key('vote', q) for q in queries])}")
        out.append(votes)
        for q in queries:
            prev = votes
            for stage, runner in _RUNNERS.items():
                prev = delayed(runner, pure=True)(task(stage, q), prev, dask_key_name=name(stage, q))
                out.append(prev)
    return out
