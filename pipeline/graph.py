"""One Dask graph over all clips and all their query frames.

Task keys carry content tokens (``vote-<clip>-q002-<token>``): the same workflow gives
the same keys, and the same key means the same result, which is what resuming relies on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from dask.delayed import Delayed, delayed

from . import tasks
from .records import stage_key
from .settings import MethodSettings
from .sources import Clip

# the sections of the method settings each stage depends on
STAGE_SECTIONS = {
    "ingest": ("ofs", "tfs"),
    "vote": ("difference", "threshold", "voting", "shadows", "scaling"),
    "superpixels": ("superpixels", "scaling"),
    "morphology": ("morphology", "scaling"),
    "instances": ("instances", "scaling"),
}
_RUNNERS = {
    "vote": tasks.run_vote,
    "superpixels": tasks.run_superpixels,
    "morphology": tasks.run_morphology,
    "instances": tasks.run_instances,
}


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
    prev = _plan("ingest", [f"source:{fingerprint['blake2b']}"], ingest_settings)
    plan.stages[("ingest", None)] = prev
    ingest = prev
    for q in range(method.tfs.count):
        prev = ingest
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
        ingest_plan = plan.stages[("ingest", None)]
        ingest = delayed(tasks.run_ingest, pure=True)(
            tasks.StageTask(str(run_dir), clip, "ingest", ingest_plan.key, None, method, ingest_plan.basis, force),
            fingerprints[clip.name],
            resize,
            dask_key_name=f"ingest-{clip.name}-{ingest_plan.key.split('-')[-1]}",
        )
        out.append(ingest)
        for q in range(method.tfs.count):
            prev = ingest
            for stage, runner in _RUNNERS.items():
                sp = plan.stages[(stage, q)]
                prev = delayed(runner, pure=True)(
                    tasks.StageTask(str(run_dir), clip, stage, sp.key, q, method, sp.basis, force),
                    prev,
                    dask_key_name=f"{stage}-{clip.name}-q{q:03d}-{sp.key.split('-')[-1]}",
                )
                out.append(prev)
    return out
