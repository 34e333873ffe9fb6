"""``label run``: plan, schedule, record and export one workflow."""

from __future__ import annotations

import datetime as _dt
import fnmatch
import multiprocessing
import os
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import dask
from dask.callbacks import Callback
from dask.delayed import delayed

from . import __version__, export, store
from .errors import UserError
from .evaluate import Prediction, score_cdnet, score_masks, summarize
from .graph import build_graph, plan_clip
from .lock import RunLock
from .metrics import Counts
from .records import Records, atomic_write_json
from .sources import expand_clips, fingerprint
from .status import clip_states, recompute_reasons
from .tasks import StageResult
from .workflow import Workflow


@dataclass
class ClipSummary:
    name: str
    status: str = "ok"
    error: str | None = None
    stages: dict = field(default_factory=lambda: defaultdict(int))  # status -> count
    seconds: dict = field(default_factory=lambda: defaultdict(float))  # stage -> seconds
    n_ofs: int = 0
    unregistered: int = 0  # OFS frames that registration (ofs.stabilize) found no motion for
    queries: int = 0
    instances: int = 0
    metrics: dict | None = None

    def as_dict(self) -> dict:
        return {"name": self.name, "status": self.status, "error": self.error, "stages": dict(self.stages),
                "seconds": {k: round(v, 3) for k, v in self.seconds.items()}, "n_ofs": self.n_ofs,
                "unregistered": self.unregistered, "queries": self.queries, "instances": self.instances,
                "metrics": self.metrics}


@dataclass
class RunSummary:
    run_dir: Path
    clips: list[ClipSummary]
    seconds: float
    exported: list[Path]
    metrics: dict | None = None
    stopped_by: StageResult | None = None

    @property
    def failed(self) -> list[ClipSummary]:
        return [c for c in self.clips if c.status != "ok"]


def resolve_run_dir(workflow: Workflow, output: str | Path | None) -> Path:
    return Path(output).expanduser().resolve() if output else workflow.resolve(workflow.output).resolve()


def prepare_run_dir(run_dir: Path) -> None:
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        probe = run_dir / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise UserError(f"{run_dir}: cannot write the run directory ({exc.strerror})") from None


class FailFast(Exception):
    """Raised from the progress callback to stop a run at its first failed clip."""


class _Progress(Callback):
    """Hands each finished task's result of a local scheduler to a callback."""

    def __init__(self, on_task):
        super().__init__()
        self.on_task = on_task

    def _posttask(self, key, result, dsk, state, id):
        self.on_task(result)


def _local_options(name: str, workers: int | None, pool=None) -> dict:
    """dask.compute options of a local scheduler."""
    options = {"num_workers": workers} if workers else {}
    if name == "processes":
        options["chunksize"] = 1  # dask batches 6 ready tasks to one process by default: serial for us
        if pool is not None:
            options["pool"] = pool
    return options


@contextmanager
def worker_pool(scheduler: str | None, workers: int | None):
    """The worker processes of a run on the processes scheduler (None for any other scheduler).

    One pool serves the whole run, the stage graph and the exports. Where the platform has
    it, workers are forked from a server that imported the tasks' modules once (forkserver
    with preloading), so that a worker does not start an interpreter and import OpenCV,
    scikit-image, zarr and Dask again; a fork of the server, not of this process, so no
    thread of this process (zarr's event loop) is copied.
    """
    if scheduler != "processes":
        yield None
        return
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["pipeline.tasks", "pipeline.run"])
    else:
        context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(workers or os.cpu_count() or 1, mp_context=context)
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def compute_values(jobs: list, scheduler: str | None, workers: int | None, pool=None) -> list:
    """The values of a few independent delayed jobs, on the run's scheduler (checked by :func:`compute`)."""
    if not jobs:
        return []
    if scheduler and "://" in scheduler:
        from distributed import Client

        with Client(scheduler, timeout="10s") as client:
            return client.gather(client.compute(jobs))
    name = scheduler or "threads"
    return list(dask.compute(*jobs, scheduler=name, **_local_options(name, workers, pool)))


def compute(graph: list, scheduler: str | None, workers: int | None, on_task, pool=None) -> None:
    """Run the graph on the threaded (default), processes, synchronous or a dask.distributed scheduler.

    Results reach ``on_task`` as they finish; an exception it raises stops the run.
    """
    if not graph:
        return
    if scheduler and "://" in scheduler:
        from distributed import Client, as_completed

        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise UserError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})") from None
        with client:
            futures = client.compute(graph)
            try:
                for fut in as_completed(futures):
                    on_task(fut.result())
            finally:
                client.cancel(futures)
        return
    name = scheduler or "threads"
    if name not in ("threads", "processes", "synchronous", "sync"):
        raise UserError(f"--scheduler {scheduler}: use threads, processes, synchronous or a tcp:// address")
    with _Progress(on_task):
        dask.compute(*graph, scheduler=name, **_local_options(name, workers, pool))


def _evaluate_clip(run_dir: Path, clip) -> tuple[Counts | None, dict | None]:
    """Pooled counts and the summary of a clip's masks against its ground truth (:mod:`pipeline.evaluate`'s rules)."""
    if clip.ground_truth is None:
        return None, None
    group = store.clip_group(run_dir, clip.name, mode="r")
    preds = [Prediction(clip.name, name, group["instances"][q] > 0)
             for q, name in enumerate(group.attrs["query_names"])]
    gt = clip.ground_truth
    scores = list(score_cdnet(preds, gt.parent) if gt.name == "groundtruth" else score_masks(preds, gt))
    if not scores:
        return None, None
    total = Counts()
    for sc in scores:
        total += sc.counts
    return total, summarize(scores)


def finish_clip(run_dir: Path, clip, export_settings: dict, masks_dir: Path) -> dict:
    """A labelled clip's export entries (images, masks, annotations), sizes and scores.

    One job per clip, run on the run's scheduler, so that clips finish in parallel.
    """
    group = store.clip_group(run_dir, clip.name, mode="r")
    queries = len(group.attrs["tfs"])
    entries = export.export_clip(run_dir, clip.name, export_settings, masks_dir)
    counts, metrics = _evaluate_clip(run_dir, clip)
    return {"n_ofs": int(group["ofs"].shape[0]), "unregistered": len(group.attrs.get("ofs_unregistered") or []),
            "queries": queries,
            "instances": sum(len(e["annotations"]) for e in entries), "counts": counts, "metrics": metrics,
            "entries": entries}


def known_clips(run_dir: Path) -> frozenset[str]:
    folder = run_dir / "records"
    return frozenset(p.name for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else frozenset()


def plan_workflow(workflow: Workflow, run_dir: Path, *, use_cache: bool = True):
    """Clips, fingerprints and plans of a workflow; a clip whose source cannot be read is failed.

    Content hashes are cached in ``RUN_DIR/cache/`` once the run directory exists.
    """
    clips = expand_clips(workflow, known_clips(run_dir))
    summaries = {c.name: ClipSummary(c.name) for c in clips}
    prints, plans = {}, []
    cache_dir = run_dir / "cache" if use_cache and run_dir.is_dir() else None
    for clip in clips:
        try:
            prints[clip.name] = fingerprint(clip, cache_dir / f"{clip.name}-source.json" if cache_dir else None)
        except OSError as exc:
            gone = not clip.path.exists()
            summaries[clip.name].status = "failed"
            summaries[clip.name].error = (
                f"ingest: {clip.path}: source removed since the last run" if gone
                else f"ingest: {clip.path}: cannot read the source ({exc.strerror or exc})"
            )
            continue
        plans.append(plan_clip(clip, workflow.method, prints[clip.name], workflow.resize))
    return clips, summaries, prints, plans


def run_workflow(
    workflow: Workflow,
    *,
    output: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    force: bool = False,
    only: list[str] | None = None,
    fail_fast: bool = False,
    on_plan=None,
    on_start=None,
    on_task=None,
) -> RunSummary:
    """Label every clip of a workflow and export the results.

    ``on_plan(reasons)`` gets the lines saying why stored results are recomputed;
    ``on_start(n_tasks)`` and ``on_task(result)`` report progress. ``only`` takes clip
    names or globs of them. Raises :class:`UserError` before anything is written for a
    bad workflow or path, or when another run holds the run directory.
    """
    t0 = time.perf_counter()
    if workflow.demo is not None:
        from .demo import ensure_demo

        d = workflow.demo
        ensure_demo(workflow.resolve(d.directory), clips=d.clips, frames=d.frames, width=d.width,
                    height=d.height, seed=d.seed, shadows=d.shadows, shake=d.shake)
    run_dir = resolve_run_dir(workflow, output)
    clips, summaries, prints, plans = plan_workflow(workflow, run_dir)
    if only:
        unknown = [o for o in only if not any(fnmatch.fnmatchcase(c.name, o) for c in clips)]
        if unknown:
            names = ", ".join(c.name for c in clips)
            raise UserError(f"--only {unknown[0]}: no clip of {workflow.source} has that name (clips: {names})")
    prepare_run_dir(run_dir)
    with RunLock(run_dir), worker_pool(scheduler, workers) as pool:
        return _run_locked(workflow, run_dir, clips, summaries, prints, plans, t0, scheduler=scheduler,
                           workers=workers, pool=pool, force=force, only=only, fail_fast=fail_fast,
                           on_plan=on_plan, on_start=on_start, on_task=on_task)


def _selected(name: str, only: list[str] | None) -> bool:
    return not only or any(fnmatch.fnmatchcase(name, o) for o in only)


def _run_locked(workflow, run_dir, clips, summaries, prints, plans, t0, *, scheduler, workers, pool, force, only,
                fail_fast, on_plan, on_start, on_task) -> RunSummary:
    method = workflow.method
    store.init_store(run_dir, {"dynlabel": __version__, "workflow": workflow.name})
    records = Records(run_dir)
    chosen = [p for p in plans if _selected(p.clip.name, only)]
    if on_plan and not force:
        states = [s for p in chosen for s in clip_states(records, p)]
        on_plan(recompute_reasons(states))
    results: list[StageResult] = []

    def collect(result: StageResult | list[StageResult]):
        batch = result if isinstance(result, list) else [result]  # the vote task answers for every query
        results.extend(batch)
        if on_task:
            on_task(result)
        failed = next((r for r in batch if r.status == "failed"), None)
        if fail_fast and failed:
            raise FailFast(failed)

    graph = build_graph(run_dir, chosen, method, prints, workflow.resize, force=force)
    if on_start:
        on_start(len(graph))
    stopped = None
    try:
        compute(graph, scheduler, workers, collect, pool)
    except FailFast as exc:
        stopped = exc.args[0]
    for plan in plans:  # clips left out by --only count as done when all their records match
        if plan not in chosen:
            for s in clip_states(records, plan):
                results.append(StageResult(s.clip, s.stage, s.query, "reused" if s.state == "done" else "not run"))
    for r in results:
        s = summaries[r.clip]
        s.stages[r.status] += 1
        s.seconds[r.stage] += r.seconds
        if r.status == "failed" and s.status == "ok":
            s.status, s.error = "failed", f"{r.stage}: {r.error}"
        elif r.status == "blocked" and s.status == "ok":
            s.status, s.error = "failed", r.error
    expected = {p.clip.name: len(p.stages) for p in plans}
    for s in summaries.values():
        if s.status == "ok" and sum(v for k, v in s.stages.items() if k in ("done", "reused")) < expected.get(s.name, 0):
            s.status = "not run"
            s.error = "stopped by --fail-fast" if stopped else "left out by --only"

    by_name = {c.name: c for c in clips}
    ok = [s.name for s in summaries.values() if s.status == "ok"]
    export_settings = workflow.export.model_dump(mode="json")
    jobs = [delayed(finish_clip)(run_dir, by_name[name], export_settings, run_dir / "masks",
                                 dask_key_name=f"export-{name}") for name in ok]
    finished = dict(zip(ok, compute_values(jobs, scheduler, workers, pool)))
    pooled = Counts()
    any_gt = False
    for name, done in finished.items():
        s = summaries[name]
        s.n_ofs, s.queries, s.instances, s.metrics = done["n_ofs"], done["queries"], done["instances"], done["metrics"]
        s.unregistered = done["unregistered"]
        if done["counts"] is not None:
            pooled += done["counts"]
            any_gt = True

    manifest = {
        "dynlabel": __version__,
        "finished": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "workflow": {"name": workflow.name, "file": workflow.source, "preset": workflow.preset},
        "settings": method.model_dump(mode="json"),
        "export": export_settings,
        "clips": [{**summaries[c.name].as_dict(), "source": c.describe()} for c in clips],
        "metrics": pooled.as_dict() if any_gt else None,
    }
    atomic_write_json(run_dir / export.MANIFEST, manifest)
    entries = {name: done["entries"] for name, done in finished.items()}
    exported = export.export_coco(run_dir, overwrite=True, entries=entries)
    return RunSummary(run_dir, list(summaries.values()), time.perf_counter() - t0, exported,
                      manifest["metrics"], stopped_by=stopped)
