"""What a run directory holds for a workflow: per clip and stage, done, stale (why), missing or failed."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from .graph import ClipPlan
from .records import STAGE_VERSIONS, Records


@dataclass(frozen=True)
class StageState:
    clip: str
    stage: str
    query: int | None
    state: str  # "done", "stale", "missing", "failed"
    why: str = ""


def _diff(old, new, path: str = "") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in list(old) + [k for k in new if k not in old]:
            out += _diff(old.get(k), new.get(k), f"{path}.{k}" if path else str(k))
        return out
    return [] if old == new else [f"{path} {old!r} -> {new!r}".replace("'", "")]


def why_stale(record: dict, plan, stage: str) -> str:
    """A reason in words: a setting that changed, the code, the source, or an input."""
    if record.get("version") != STAGE_VERSIONS[stage]:
        return f"code of the {stage} stage changed (version {record.get('version')} -> {STAGE_VERSIONS[stage]})"
    diffs = _diff(record.get("settings", {}), plan.settings)
    if diffs:
        return ", ".join(diffs)
    old_inputs, new_inputs = record.get("inputs", []), plan.inputs
    if old_inputs and new_inputs and old_inputs[0] != new_inputs[0]:
        first = new_inputs[0]
        return "the source changed" if first.startswith("source:") else f"its input ({first.split('-')[0]}) changed"
    return "its record does not match"


def clip_states(records: Records, plan: ClipPlan) -> list[StageState]:
    states = []
    name = plan.clip.name
    for (stage, q), sp in plan.stages.items():
        rec = records.read(name, stage, q)
        if rec is not None and rec.get("key") == sp.key:
            states.append(StageState(name, stage, q, "done"))
            continue
        fail = records.read_failure(name, stage, q)
        if fail is not None and fail.get("key") == sp.key:
            states.append(StageState(name, stage, q, "failed", fail.get("error", "")))
        elif rec is not None:
            states.append(StageState(name, stage, q, "stale", why_stale(rec, sp, stage)))
        else:
            states.append(StageState(name, stage, q, "missing"))
    return states


def summarize(states: list[StageState]) -> list[tuple[str, str, str, str]]:
    """(clip, stage, state, detail) rows, the queries of one stage folded into one row."""
    rows = []
    groups: dict[tuple[str, str], list[StageState]] = {}
    for s in states:
        groups.setdefault((s.clip, s.stage), []).append(s)
    for (clip, stage), items in groups.items():
        counts = Counter(s.state for s in items)
        worst = next(st for st in ("failed", "stale", "missing", "done") if counts[st])
        detail_items = [s for s in items if s.state == worst and s.why]
        detail = detail_items[0].why if detail_items else ""
        if len(items) > 1:
            share = ", ".join(f"{counts[k]} {k}" for k in ("done", "stale", "missing", "failed") if counts[k])
            detail = f"{share}" + (f": {detail}" if detail else "")
        rows.append((clip, stage, worst, detail))
    return rows


def recompute_reasons(states: list[StageState]) -> list[str]:
    """Lines like ``superpixels of clip bahnhof-03: n_segments 400 -> 800`` for stale results."""
    seen = []
    roots = [s for s in states if s.state == "stale" and not s.why.startswith("its input")]
    for clip, stage, _state, detail in summarize(roots):
        why = detail.split(": ", 1)[-1] if ": " in detail else detail
        line = f"{stage} of clip {clip}: {why}"
        if line not in seen:
            seen.append(line)
    return seen
