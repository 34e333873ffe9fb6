"""``label report``: a static HTML report of a run, images as files beside it, no server.

``RUN_DIR/report/index.html`` is the overview; each clip has its own page with a contact sheet
of its query frames and, per query frame, the steps of the paper's Figure 2 side by side.
"""

from __future__ import annotations

import html
import json
import os
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
from skimage.segmentation import find_boundaries

from stages.difference import absolute_difference, intensity
from stages.threshold import adaptive_binary_difference, binary_difference

from . import store
from .errors import UserError
from .evaluate import ground_truth_file
from .export import read_manifest
from .metrics import IGNORED
from .overlay import draw_instances
from .records import QUERY_STAGES, Records, atomic_write_text

THUMB_WIDTH = 320
STEPS = ("query", "ADF", "BDF", "vote count", "voted mask", "superpixels", "superpixel mask", "instances")

CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
td:first-child, th:first-child { text-align: left; }
.sheet { display: flex; flex-wrap: wrap; gap: 8px; }
.sheet figure, .steps figure { margin: 0; }
figcaption { font-size: 0.8em; color: #555; }
.steps { display: grid; grid-template-columns: repeat(4, 1fr); gap: 6px; margin-bottom: 2em; }
.steps img, .sheet img { width: 100%; max-width: 320px; display: block; }
.failed { color: #b00; }
"""


def _page(title: str, body: str) -> str:
    return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>\n{body}\n</body></html>\n")


def _save(path: Path, rgb: np.ndarray, thumb: bool = False) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    img = rgb if rgb.ndim == 3 else np.dstack([rgb] * 3)
    if thumb and img.shape[1] > THUMB_WIDTH:
        h = round(img.shape[0] * THUMB_WIDTH / img.shape[1])
        img = cv2.resize(img, (THUMB_WIDTH, h), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if not ok:
        raise UserError(f"{path}: could not encode the image")
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(buf.tobytes())
    os.replace(tmp, path)


def _mask_rgb(mask: np.ndarray) -> np.ndarray:
    return np.dstack([mask.astype(np.uint8) * 255] * 3)


def _heat(count: np.ndarray, n: int) -> np.ndarray:
    scaled = np.clip(count.astype(np.float32) * (255.0 / max(n, 1)), 0, 255).astype(np.uint8)
    return cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_INFERNO), cv2.COLOR_BGR2RGB)


def _ground_truth(source: dict, frame: str, shape) -> np.ndarray | None:
    folder = source.get("ground_truth")
    f = ground_truth_file(Path(folder), frame) if folder else None
    if f is None:
        return None
    gt = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
    if gt.shape != shape:
        gt = cv2.resize(gt, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)
    return gt


def _errors_overlay(rgb: np.ndarray, pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """True positives green, false positives red, false negatives blue; unscored pixels untouched."""
    positive = gt == 255 if gt.max() > 1 else gt == 1
    scored = ~np.isin(gt, IGNORED)
    out = (rgb.astype(np.float32) * 0.5).astype(np.uint8)
    out[pred & positive & scored] = (0, 200, 0)
    out[pred & ~positive & scored] = (230, 30, 30)
    out[~pred & positive & scored] = (40, 90, 255)
    return out


def _figure(src: str, caption: str, href: str | None = None) -> str:
    img = f"<img src='{html.escape(src)}' alt='{html.escape(caption)}' loading='lazy'>"
    if href:
        img = f"<a href='{html.escape(href)}'>{img}</a>"
    return f"<figure>{img}<figcaption>{html.escape(caption)}</figcaption></figure>"


def _stage_seconds(run_dir: Path, clip: str) -> dict:
    seconds = defaultdict(float)
    for f in (Records(run_dir).root / clip).glob("*.json"):
        if f.name.endswith(".failed.json"):
            continue
        try:
            rec = json.loads(f.read_text())
        except json.JSONDecodeError:
            continue
        seconds[rec.get("stage", "?")] += float(rec.get("seconds", 0))
    return seconds


def _clip_page(run_dir: Path, out: Path, clip: dict) -> tuple[str, dict]:
    """Write a clip's images and page; return the page's name and the clip's overview figures."""
    name = clip["name"]
    group = store.clip_group(run_dir, name, mode="r")
    attrs = group.attrs
    ofs = group["ofs"]
    img_dir = out / "img" / name
    sheet, steps_html = [], []
    coverage = []
    motions = attrs.get("ofs_motion")
    for q, (i, frame) in enumerate(zip(attrs["tfs"], attrs["query_names"])):
        query = ofs[i]  # as shot: the instances are in its coordinates
        steps = store.ofs_frame(group, i, motions)  # registered: the steps up to the mask are in its coordinates
        labels = group["instances"][q]
        coverage.append(float((labels > 0).mean()))
        _save(out / f"img/{name}/{frame}-instances-thumb.png", draw_instances(query, labels), thumb=True)
        sheet.append(_figure(f"../img/{name}/{frame}-instances-thumb.png", f"{frame}: {int(labels.max())} instances",
                             href=f"#{frame}"))
        other = 0 if i != 0 else 1
        settings = attrs["settings"]
        q_int = intensity(steps, settings["difference"]["intensity"])
        other_frame = store.ofs_frame(group, other, motions)
        adf = absolute_difference(q_int, intensity(other_frame, settings["difference"]["intensity"]))
        t = settings["threshold"]
        if t["method"] == "noise":
            noise = group["noise" if q_int.ndim == 3 else "noise_grey"][:]
            adf_c = absolute_difference(q_int, intensity(other_frame, settings["difference"]["intensity"]),
                                        per_channel=True)
            bdf = adaptive_binary_difference(adf_c, noise, t["noise_k"], t["min_level"], t.get("max_level", 255.0))
        else:
            bdf = binary_difference(adf, t["k"])
        sp = group["superpixels"][q]
        boundaries = steps.copy()
        if sp.max() > 0:
            boundaries[find_boundaries(sp, mode="inner")] = (255, 230, 0)
        n_bdf = ofs.shape[0] - 1
        images = {
            "query": steps,
            "ADF": cv2.applyColorMap(adf, cv2.COLORMAP_VIRIDIS)[..., ::-1],
            "BDF": _mask_rgb(bdf),
            "vote count": _heat(group["vote"][q], n_bdf),
            "voted mask": _mask_rgb(group["voted"][q]),
            "superpixels": boundaries,
            "superpixel mask": _mask_rgb(group["superpixel_mask"][q]),
            "instances": draw_instances(query, labels),
        }
        gt = _ground_truth(clip.get("source", {}), frame, labels.shape)
        if gt is not None:
            images["errors against ground truth"] = _errors_overlay(query, labels > 0, gt)
        figs = []
        for step, img in images.items():
            slug = step.replace(" ", "-")
            _save(img_dir / f"{frame}-{slug}.png", img)
            _save(img_dir / f"{frame}-{slug}-thumb.png", img, thumb=True)
            caption = step if step != "ADF" else f"ADF against OFS frame {attrs['ofs_names'][other]}"
            if step == "BDF":
                caption = "its BDF (" + ("noise threshold" if t["method"] == "noise" else "mean + k x std") + ")"
            figs.append(_figure(f"../img/{name}/{frame}-{slug}-thumb.png", caption,
                                href=f"../img/{name}/{frame}-{slug}.png"))
        steps_html.append(f"<h3 id='{html.escape(frame)}'>{html.escape(frame)} (source frame "
                          f"{attrs['query_source_indices'][q]})</h3><div class='steps'>{''.join(figs)}</div>")
    legend = ("<p>Errors: <span style='color:#0a0'>true positive</span>, <span style='color:#d22'>false positive"
              "</span>, <span style='color:#36f'>false negative</span>.</p>")
    body = (f"<p><a href='../index.html'>overview</a> &middot; source {html.escape(attrs['source']['path'])}, "
            f"{ofs.shape[0]} OFS frames of {ofs.shape[2]}x{ofs.shape[1]}</p>"
            f"<h2>Query frames</h2><div class='sheet'>{''.join(sheet)}</div>"
            f"<h2>Steps</h2>{legend}{''.join(steps_html)}")
    page = f"clips/{name}.html"
    atomic_write_text(out / page, _page(f"clip {name}", body))
    return page, {"coverage": float(np.mean(coverage)) if coverage else 0.0, "queries": len(attrs["tfs"])}


def _plots(out: Path, evaluation: dict) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(evaluation["clips"])
    f1 = [evaluation["clips"][n]["f1"] for n in names]
    fig, ax = plt.subplots(figsize=(max(4, 0.6 * len(names) + 2), 3.2))
    ax.bar(range(len(names)), f1, color="#4a7")
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
    ax.set_ylim(0, 1)
    ax.set_ylabel("F1 (pooled)")
    fig.tight_layout()
    (out / "img").mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "img" / "f1-per-clip.png", dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(3.6, 3.4))
    frames = evaluation["frames"]
    ax.scatter([f["recall"] for f in frames], [f["precision"] for f in frames], s=12, alpha=0.7, label="frames")
    ax.scatter([evaluation["clips"][n]["recall"] for n in names], [evaluation["clips"][n]["precision"] for n in names],
               s=40, marker="s", label="clips")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "img" / "precision-recall.png", dpi=100)
    plt.close(fig)
    return ["img/f1-per-clip.png", "img/precision-recall.png"]


def _stage_order(stage: str) -> int:
    order = ("ingest", "background", *QUERY_STAGES)
    return order.index(stage) if stage in order else len(order)


def _fmt(x) -> str:
    return "-" if x is None or (isinstance(x, float) and x != x) else f"{x:.3f}"


def write_report(run_dir: Path) -> Path:
    """Write ``RUN_DIR/report/`` and return the path of its ``index.html``."""
    run_dir = Path(run_dir)
    manifest = read_manifest(run_dir)
    out = run_dir / "report"
    rows, failed = [], []
    total_seconds: dict = defaultdict(float)
    for clip in manifest["clips"]:
        if clip["status"] != "ok":
            failed.append(f"<li class='failed'>{html.escape(clip['name'])}: {html.escape(str(clip['error']))}</li>")
            continue
        page, info = _clip_page(run_dir, out, clip)
        seconds = _stage_seconds(run_dir, clip["name"])
        for k, v in seconds.items():
            total_seconds[k] += v
        f1 = clip["metrics"]["f1"] if clip.get("metrics") else None
        rows.append(f"<tr><td><a href='{page}'>{html.escape(clip['name'])}</a></td><td>{clip['n_ofs']}</td>"
                    f"<td>{info['queries']}</td><td>{clip['instances']}</td><td>{100 * info['coverage']:.2f} %</td>"
                    f"<td>{sum(seconds.values()):.1f}</td><td>{_fmt(f1)}</td></tr>")
    n_queries = sum(c["queries"] for c in manifest["clips"] if c["status"] == "ok")
    n_inst = sum(c["instances"] for c in manifest["clips"] if c["status"] == "ok")
    body = [f"<p>Workflow <b>{html.escape(manifest['workflow']['name'])}</b> (preset "
            f"{html.escape(manifest['workflow']['preset'])}), finished {html.escape(manifest['finished'])}: "
            f"{len(rows)} clips labelled, {len(failed)} failed, {n_queries} query frames, {n_inst} instances.</p>",
            "<h2>Clips</h2><table><tr><th>clip</th><th>OFS frames</th><th>queries</th><th>instances</th>"
            "<th>mask coverage</th><th>seconds</th><th>F1</th></tr>" + "".join(rows) + "</table>"]
    if failed:
        body.append("<h2>Failed clips</h2><ul>" + "".join(failed) + "</ul>")
    if total_seconds:
        body.append("<h2>Time per stage</h2><table><tr><th>stage</th><th>seconds (all clips)</th></tr>"
                    + "".join(f"<tr><td>{k}</td><td>{total_seconds[k]:.2f}</td></tr>"
                              for k in sorted(total_seconds, key=_stage_order))
                    + "</table>")
    evaluation_path = run_dir / "evaluation.json"
    if evaluation_path.is_file():
        evaluation = json.loads(evaluation_path.read_text())
        table = ["<table><tr><th>level</th><th>name</th><th>frames</th><th>precision</th><th>recall</th>"
                 "<th>F1</th><th>mean frame F1</th></tr>"]
        for level in ("clips", "sequences"):
            for name, s in evaluation[level].items():
                table.append(f"<tr><td>{level[:-1]}</td><td>{html.escape(name)}</td><td>{s['frames']}</td>"
                             f"<td>{_fmt(s['precision'])}</td><td>{_fmt(s['recall'])}</td><td>{_fmt(s['f1'])}</td>"
                             f"<td>{_fmt(s['mean_frame_f1'])}</td></tr>")
        s = evaluation["overall"]
        table.append(f"<tr><td>overall</td><td></td><td>{s['frames']}</td><td>{_fmt(s['precision'])}</td>"
                     f"<td>{_fmt(s['recall'])}</td><td>{_fmt(s['f1'])}</td><td>{_fmt(s['mean_frame_f1'])}</td></tr>")
        plots = "".join(f"<img src='{p}' alt='{p}'>" for p in _plots(out, evaluation))
        body.append(f"<h2>Evaluation ({html.escape(evaluation['format'])}, against "
                    f"{html.escape(evaluation['ground_truth'])})</h2>" + "".join(table) + "</table>" + plots)
    index = out / "index.html"
    atomic_write_text(index, _page(f"dynlabel report: {manifest['workflow']['name']}", "\n".join(body)))
    return index
