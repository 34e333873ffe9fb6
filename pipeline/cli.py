"""The ``label`` command."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table

from .errors import UserError

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Label dynamic objects in static-camera clips.")
export_app = typer.Typer(no_args_is_help=True, help="Export a finished run again, without recomputing.")
app.add_typer(export_app, name="export")
import_app = typer.Typer(no_args_is_help=True, help="Import labelled data from elsewhere as COCO instances.")
app.add_typer(import_app, name="import")

err = Console(stderr=True, highlight=False)
out = Console(highlight=False, width=None if sys.stdout.isatty() else 120)


def _fail(exc: Exception, code: int = 2):
    for line in str(exc).splitlines():
        err.print(f"[red]error:[/red] {line}", markup=True, soft_wrap=True)
    raise typer.Exit(code)


def _fmt(x) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3f}"


def _summary_table(summary) -> Table:
    table = Table(title=f"run {summary.run_dir}")
    for col in ("clip", "status", "OFS", "queries", "instances", "computed", "reused", "seconds", "F1"):
        table.add_column(col, justify="left" if col in ("clip", "status") else "right")
    for c in summary.clips:
        status = "[green]ok[/green]" if c.status == "ok" else "[red]failed[/red]"
        f1 = _fmt(c.metrics["f1"]) if c.metrics else "-"
        table.add_row(c.name, status, str(c.n_ofs), str(c.queries), str(c.instances), str(c.stages.get("done", 0)),
                      str(c.stages.get("reused", 0)), f"{sum(c.seconds.values()):.1f}", f1)
    return table


@app.command()
def run(
    workflow: Annotated[Path, typer.Argument(help="workflow YAML file")],
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="run directory (overrides `output:`)")] = None,
    workers: Annotated[Optional[int], typer.Option(min=1, help="worker threads or processes of a local scheduler")] = None,
    scheduler: Annotated[
        Optional[str], typer.Option(help="threads (default), processes, synchronous, or a dask.distributed address")
    ] = None,
    force: Annotated[bool, typer.Option(help="recompute everything")] = False,
    only: Annotated[Optional[list[str]], typer.Option(help="run only this clip (a name or glob; repeatable)")] = None,
    fail_fast: Annotated[bool, typer.Option(help="stop at the first failed clip")] = False,
    report: Annotated[bool, typer.Option(help="write the HTML report at the end")] = True,
    progress: Annotated[bool, typer.Option(help="show a progress bar")] = True,
):
    """Label every clip of WORKFLOW and export COCO instances and masks."""
    from .run import run_workflow
    from .workflow import load_workflow

    try:
        wf = load_workflow(workflow)
        bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                       console=err, disable=not progress, transient=False)
        state = {}

        def on_plan(reasons):
            for line in reasons:
                err.print(f"recomputing {line}", soft_wrap=True, markup=False)

        def on_start(n):
            state["task"] = bar.add_task(f"labelling {wf.name}", total=n)

        def on_task(result):
            bar.advance(state["task"])

        with bar:
            summary = run_workflow(wf, output=output, scheduler=scheduler, workers=workers, force=force,
                                   only=only, fail_fast=fail_fast, on_plan=on_plan, on_start=on_start,
                                   on_task=on_task)
    except UserError as exc:
        _fail(exc)
    out.print(_summary_table(summary))
    for c in summary.clips:
        if c.unregistered:
            err.print(f"[yellow]warning:[/yellow] clip {c.name}: {c.unregistered} of {c.n_ofs} OFS frames could not be "
                      "registered to the first (too few features matched within ofs.max_shift) and are used as shot",
                      soft_wrap=True)
    for c in summary.failed:
        label = "[red]failed:[/red]" if c.status == "failed" else "[yellow]not run:[/yellow]"
        err.print(f"{label} clip {c.name}: {c.error}", soft_wrap=True)
    if summary.metrics:
        m = summary.metrics
        out.print(f"masks against ground truth: precision {_fmt(m['precision'])}, recall {_fmt(m['recall'])}, "
                  f"F1 {_fmt(m['f1'])}")
    for p in summary.exported:
        out.print(f"wrote {p}")
    if report:
        from .report import write_report

        out.print(f"wrote {write_report(summary.run_dir)}")
    out.print(f"finished in {summary.seconds:.1f} s")
    if any(c.status == "failed" for c in summary.clips) or summary.stopped_by:
        raise typer.Exit(1)


@app.command()
def status(
    workflow: Annotated[Path, typer.Argument(help="workflow YAML file")],
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="run directory (overrides `output:`)")] = None,
):
    """Per clip and stage: done, stale (why), missing or failed (the error), and totals."""
    from collections import Counter

    from .records import Records
    from .run import plan_workflow, resolve_run_dir
    from .status import clip_states, summarize
    from .workflow import load_workflow

    try:
        wf = load_workflow(workflow)
        run_dir = resolve_run_dir(wf, output)
        clips, summaries, _, plans = plan_workflow(wf, run_dir)
    except UserError as exc:
        _fail(exc)
    records = Records(run_dir)
    table = Table(title=f"status of {run_dir}")
    for col in ("clip", "stage", "state", "detail"):
        table.add_column(col)
    colours = {"done": "green", "stale": "yellow", "missing": "white", "failed": "red"}
    totals: Counter = Counter()
    for plan in plans:
        states = clip_states(records, plan)
        totals.update(s.state for s in states)
        for clip, stage, state, detail in summarize(states):
            table.add_row(clip, stage, f"[{colours[state]}]{state}[/{colours[state]}]", detail)
    for s in summaries.values():
        if s.status == "failed":
            totals["failed"] += 1
            table.add_row(s.name, "ingest", "[red]failed[/red]", s.error or "")
    out.print(table)
    out.print("totals: " + ", ".join(f"{totals[k]} {k}" for k in ("done", "stale", "missing", "failed")))


@app.command()
def evaluate(
    predictions: Annotated[Path, typer.Argument(help="a run directory, or a folder of predicted PNG masks")],
    gt: Annotated[Path, typer.Option("--gt", help="ground truth: a CDnet folder, Cityscapes gtFine, masks, or a COCO JSON")],
    format: Annotated[str, typer.Option("--format", "-f", help="cdnet, cityscapes, masks or coco")] = "cdnet",
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="folder for JSON and CSV (default: PREDICTIONS)")] = None,
    categories: Annotated[
        str, typer.Option(help="Cityscapes categories fused into `dynamic` (comma-separated), with the `dynamic` label")
    ] = "human,vehicle",
):
    """Score masks against ground truth: pooled precision, recall, F1 and the mean per-frame F1."""
    from .evaluate import evaluate as run_evaluate
    from .evaluate import write_results

    try:
        cats = tuple(c.strip() for c in categories.split(",") if c.strip())
        result = run_evaluate(predictions, gt, format, categories=cats)
        written = write_results(result, output or predictions)
    except UserError as exc:
        _fail(exc)
    table = Table(title=f"{predictions} against {gt} ({format})")
    for col in ("level", "name", "frames", "TP", "FP", "FN", "precision", "recall", "F1", "mean frame F1"):
        table.add_column(col, justify="left" if col in ("level", "name") else "right")

    def row(level, name, s):
        table.add_row(level, name, str(s["frames"]), str(s["tp"]), str(s["fp"]), str(s["fn"]), _fmt(s["precision"]),
                      _fmt(s["recall"]), _fmt(s["f1"]), _fmt(s["mean_frame_f1"]))

    for level in ("clips", "sequences"):
        for name, s in result[level].items():
            row(level[:-1], name, s)
    row("overall", "", result["overall"])
    out.print(table)
    for p in written:
        out.print(f"wrote {p}")
    if (Path(output or predictions) / "manifest.json").is_file() and (Path(output or predictions) / "report").is_dir():
        from .report import write_report

        out.print(f"wrote {write_report(Path(output or predictions))} (with the evaluation)")


@app.command()
def report(run_dir: Annotated[Path, typer.Argument(help="a finished run directory")]):
    """Write the static HTML report of a run (RUN_DIR/report/index.html)."""
    from .report import write_report

    try:
        out.print(f"wrote {write_report(run_dir)}")
    except UserError as exc:
        _fail(exc)


@import_app.command("carla")
def import_carla_cmd(
    source: Annotated[Path, typer.Argument(help="folder with CameraRGB/ and CameraSeg/")],
    output: Annotated[Path, typer.Option("--output", "-o", help="COCO JSON to write")],
    carla: Annotated[str, typer.Option(help="tag table: 0.8, 0.9 or 0.9.14")] = "0.8",
    tags: Annotated[Optional[str], typer.Option(help="dynamic tags, comma-separated (instead of --carla)")] = None,
    min_area: Annotated[int, typer.Option(min=0, help="smallest instance, pixels")] = 50,
    exclude_bottom: Annotated[int, typer.Option(min=0, help="leave out this many bottom rows (the ego hood)")] = 0,
    exclude_mask: Annotated[Optional[Path], typer.Option(help="leave out the non-zero pixels of this image")] = None,
):
    """Convert CARLA renderings (tag in the red channel of the segmentation) into COCO instances."""
    from .carla import TAG_TABLES, import_carla

    try:
        if tags:
            table = tuple(int(t) for t in tags.split(","))
        elif carla in TAG_TABLES:
            table = TAG_TABLES[carla]
        else:
            raise UserError(f"--carla {carla}: use one of {', '.join(TAG_TABLES)} or give --tags")
        data = import_carla(source / "CameraRGB", source / "CameraSeg", output, tags=table, min_area=min_area,
                            exclude_bottom=exclude_bottom, exclude_mask=exclude_mask)
    except UserError as exc:
        _fail(exc)
    out.print(f"wrote {output}: {len(data['images'])} images, {len(data['annotations'])} instances")


@app.command()
def train(workflow: Annotated[Path, typer.Argument(help="training workflow YAML")]):
    """Train Mask R-CNN (static/dynamic) from COCO files: stage 1, then one model per stage-2 variant."""
    try:
        from training.config import load_train_workflow
        from training.train import run_training
    except ImportError as exc:
        _fail(UserError(f"training needs the optional extra: pip install 'dynlabel[train]' ({exc})"))
    try:
        wf = load_train_workflow(workflow)

        def on_epoch(stage, epoch, epochs, stats):
            terms = ", ".join(f"{k} {v:.3f}" for k, v in stats.items() if k.startswith("loss"))
            out.print(f"{stage} epoch {epoch}/{epochs}: {terms} ({stats['seconds']:.1f} s)")

        models = run_training(wf, on_epoch=on_epoch)
    except (UserError, FileNotFoundError, ValueError) as exc:
        _fail(exc)
    for variant, path in models.items():
        out.print(f"wrote {path} ({variant})")


@app.command()
def predict(
    model: Annotated[Path, typer.Argument(help="a model file from `label train`")],
    frames: Annotated[list[Path], typer.Argument(help="images, folders of images or videos")],
    output: Annotated[Path, typer.Option("--output", "-o", help="folder for masks and results.json")],
    score_threshold: Annotated[float, typer.Option(min=0, max=1)] = 0.5,
    device: Annotated[str, typer.Option(help="auto, cpu, cuda ...")] = "auto",
):
    """Per frame a binary mask PNG (0/255) and COCO results with scores."""
    try:
        from training.predict import predict as run_predict
    except ImportError as exc:
        _fail(UserError(f"prediction needs the optional extra: pip install 'dynlabel[train]' ({exc})"))
    try:
        n = run_predict(model, frames, output, score_threshold=score_threshold, device=device)
    except (FileNotFoundError, ValueError) as exc:
        _fail(exc)
    out.print(f"wrote {n} masks and {output / 'results.json'}")


@export_app.command("coco")
def export_coco_cmd(
    run_dir: Annotated[Path, typer.Argument(help="a finished run directory")],
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="JSON file")] = None,
    overwrite: Annotated[bool, typer.Option(help="replace a file that dynlabel did not write")] = False,
):
    """Write the COCO instances JSON of a finished run."""
    from .export import export_coco

    try:
        for p in export_coco(run_dir, output, overwrite=overwrite):
            out.print(f"wrote {p}")
    except UserError as exc:
        _fail(exc)


@export_app.command("masks")
def export_masks_cmd(
    run_dir: Annotated[Path, typer.Argument(help="a finished run directory")],
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="folder of masks")] = None,
):
    """Write one binary PNG mask (0/255) per query frame, one folder per clip."""
    from .export import export_masks

    try:
        n = export_masks(run_dir, output)
    except UserError as exc:
        _fail(exc)
    out.print(f"wrote {n} masks")


if __name__ == "__main__":
    app()
