"""Speed and memory of the pipeline against a plain reference of the paper's method, side by side.

    python benchmarks/speed.py                 # generated 1920x1080 clips, 50 OFS frames, 5 queries each
    python benchmarks/speed.py --size 640x360  # quicker
    python benchmarks/speed.py CLIP [CLIP ...] # also time the pipeline on your own clips (folders or videos)

Rows, all in one run on this machine:
  (a) a plain single-process reference of the paper's method written here: numpy, scipy and
      scikit-image, one query frame after another, the `paper` preset's values;
  (b) the pipeline, 1 worker, the `paper` preset, exact and with the fast superpixel
      setting (SLIC on the frame shrunk to a longer side of 640, only around the voted mask);
  (c) the same with 2 workers on 4 clips; workers are processes (``--scheduler processes``),
      and the same pair of runs with threads, the default scheduler, is shown too;
  peak resident memory of one worker for clips of 50 and 200 OFS frames;
  pixel F1 of (b) against (a), and on CDnet highway (``--cdnet``, by default ../shared's copy
  when it is there) the F1 against the ground truth of the exact and the fast setting.

The machine is noisy: each of (a), (b) and (c) is timed ``--repeat`` times, interleaved, and the
best time counts (as ``timeit`` does); the default preset's row once. Every timed run writes a
fresh run directory.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import zarr
from scipy import ndimage as ndi
from skimage.segmentation import slic

from pipeline.demo import generate_clip
from pipeline.run import run_workflow
from pipeline.settings import instance_kwargs, morphology_kwargs, superpixel_kwargs
from pipeline.workflow import parse_workflow
from stages.sampling import sample_tfs

# SLIC at the 640-pixel scale of the paper's frames (a third of 1080p), only around the voted mask
FAST = {"superpixels": {"max_side": 640, "region": "voted"}}
# the same shrinking as a factor: on 320x240 CDnet frames `max_side` changes nothing, so the
# quality check also runs SLIC at a third of their size, a harsher test than 1080p -> 640
FAST_FACTOR = {"superpixels": {"scale": 1 / 3, "region": "voted"}}
CDNET = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cdnet-highway-dev"


# ---------------------------------------------------------------- (a) the plain reference
def reference_masks(folder: Path, method) -> list[np.ndarray]:
    """The paper's method, plainly: numpy differences, skimage SLIC, scipy morphology."""
    files = sorted((folder / "input").glob("*"))
    frames = np.stack([cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB) for f in files])
    weights = np.array([0.299, 0.587, 0.114], np.float32)
    grey = np.stack([(f @ weights).round().astype(np.int16) for f in frames])
    h, w = grey.shape[1:]
    slic_kw, mask_kw = superpixel_kwargs(method.superpixels, method.scaling, h, w)
    morph = morphology_kwargs(method.morphology, method.scaling, h, w)
    inst = instance_kwargs(method.instances, method.scaling, h, w)
    out = []
    for qi in sample_tfs(len(frames), method.tfs.count):
        count = np.zeros((h, w), np.int32)
        for j in range(len(frames)):
            if j != qi:
                adf = np.abs(grey[qi] - grey[j])
                count += adf > adf.mean() + method.threshold.k * adf.std()
        voted = count > method.voting.tau_c * (len(frames) - 1)
        labels = slic(frames[qi], n_segments=slic_kw["n_segments"], compactness=slic_kw["compactness"],
                      sigma=slic_kw["sigma"], max_num_iter=slic_kw["max_num_iter"], start_label=1, channel_axis=-1)
        total = np.bincount(labels.ravel())
        dyn = np.bincount(labels.ravel(), weights=voted.ravel(), minlength=total.size)
        sp = ndi.binary_fill_holes((dyn > mask_kw["min_fraction"] * total)[labels])
        k = np.ones((morph["kernel_size"], morph["kernel_size"]), bool)
        dil = ndi.binary_dilation(sp, k)
        lab, n = ndi.label(dil, np.ones((3, 3)))
        keep = np.bincount(lab.ravel(), weights=sp.ravel(), minlength=n + 1) >= max(morph["min_pixels"], 1)
        keep[0] = False
        final = ndi.binary_erosion(keep[lab], k, border_value=1) | (sp & keep[lab])
        lab, n = ndi.label(final, np.ones((3, 3)))
        big = np.bincount(lab.ravel()) >= inst["min_area"]
        big[0] = False
        out.append(big[lab])
    return out


# ---------------------------------------------------------------- the pipeline
def workflow(clips: list[Path], output: Path, extra: dict | None = None):
    data = {"name": "speed", "preset": "paper", "output": str(output), "ofs": {"every": 1},
            "clips": [{"path": str(c)} for c in clips]}
    for key, value in (extra or {}).items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    return parse_workflow(data, "<speed>")


def run_pipeline(clips, output, workers, extra=None, scheduler="processes") -> tuple[float, int]:
    """Seconds and query frames of one run from scratch (the old run directory is removed first)."""
    shutil.rmtree(output, ignore_errors=True)
    wf = workflow(clips, output, extra)
    t0 = time.perf_counter()
    summary = run_workflow(wf, scheduler=scheduler, workers=workers)
    seconds = time.perf_counter() - t0
    if summary.failed:
        raise SystemExit(f"pipeline failed: {[c.error for c in summary.failed]}")
    return seconds, sum(c.queries for c in summary.clips)


def pipeline_masks(run_dir: Path, clip: str) -> list[np.ndarray]:
    group = zarr.open_group(run_dir / "store.zarr", mode="r")["clips"][clip]
    return [group["instances"][q] > 0 for q in range(len(group.attrs["tfs"]))]


def pixel_f1(a: list[np.ndarray], b: list[np.ndarray]) -> float:
    tp = sum(int((x & y).sum()) for x, y in zip(a, b))
    fp = sum(int((~x & y).sum()) for x, y in zip(a, b))
    fn = sum(int((x & ~y).sum()) for x, y in zip(a, b))
    return 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else 1.0


MEMORY_SCRIPT = """
import re, sys
from pathlib import Path
from pipeline.run import run_workflow
sys.path.insert(0, {bench!r})
from speed import workflow
run_workflow(workflow([Path({clip!r})], Path({out!r}), {extra!r}), scheduler="synchronous", force=True)
print(re.search(r"VmHWM:\\s+(\\d+) kB", open("/proc/self/status").read()).group(1))
"""


def peak_memory_mb(clip: Path, out: Path, extra=None) -> float:
    """Peak resident memory of one process running every task of one clip, as one worker would.

    Read from the process's own VmHWM: the rusage of a child reports the parent's size at
    the fork when that was larger.
    """
    code = MEMORY_SCRIPT.format(bench=str(Path(__file__).parent), clip=str(clip), out=str(out), extra=extra)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"memory run on {clip} failed: {done.stderr[-500:]}")
    return int(done.stdout.strip().splitlines()[-1]) / 1024


def ensure_clip(folder: Path, frames: int, width: int, height: int, seed: int) -> Path:
    if len(list((folder / "input").glob("*.jpg"))) != frames:
        generate_clip(folder, frames=frames, width=width, height=height, seed=seed, image_format="jpg")
    return folder


def cdnet_f1(folder: Path, work: Path) -> dict[str, float]:
    """F1 against CDnet's ground truth of the exact and the fast superpixel settings (quality.py's clips)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from quality import score

    variants = {"exact": {"preset": "paper"}, "fast": {"preset": "paper", **FAST},
                "fast, SLIC at 1/3 size": {"preset": "paper", **FAST_FACTOR}}
    return {name: score(folder, v, work / f"cdnet-{k}", 300, 6)["f1"] for k, (name, v) in enumerate(variants.items())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("clips", nargs="*", type=Path, help="more clips to time the pipeline on")
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--long-frames", type=int, default=200)
    ap.add_argument("--clips-for-scaling", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3, help="timings of (a), (b) and (c); the best counts")
    ap.add_argument("--cdnet", type=Path, default=CDNET if CDNET.is_dir() else None,
                    help="a CDnet-layout folder for the quality check of the fast setting")
    ap.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "dynlabel-speed")
    ap.add_argument("--skip-reference", action="store_true", help="leave out (a), the slow part")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    data = args.work / f"{width}x{height}"
    clips = [ensure_clip(data / f"clip-{k}", args.frames, width, height, 100 + k) for k in range(args.clips_for_scaling)]
    long_clip = ensure_clip(data / "long", args.long_frames, width, height, 200)
    runs = args.work / "runs"
    A, B_EXACT, B_FAST, C_FAST, B_THREAD, C_THREAD, B_DEFAULT = (
        "(a) reference, 1 process", "(b) pipeline, 1 worker, paper exact",
        "(b) pipeline, 1 worker process, paper + fast superpixels",
        "(c) pipeline, 2 worker processes, paper + fast superpixels",
        "(b) pipeline, 1 thread, paper + fast superpixels", "(c) pipeline, 2 threads, paper + fast superpixels",
        "(b) pipeline, 1 worker process, default preset")
    best: dict[str, float] = {}
    notes: dict[str, str] = {}

    def record(name, seconds, queries, note=""):
        spq = seconds / queries
        best[name] = min(best.get(name, spq), spq)
        notes[name] = note
        print(f"  {name}: {spq:.3f} s per query frame {note}", file=sys.stderr, flush=True)

    method = workflow(clips[:1], runs / "x").method
    for _ in range(args.repeat):  # interleaved, so that a slow spell of the machine hits all of them
        sec, n = run_pipeline(clips[:1], runs / "b-exact", 1, scheduler="threads")  # one clip: exact SLIC is slow
        record(B_EXACT, sec, n)
        if not args.skip_reference:
            t0 = time.perf_counter()
            ref = reference_masks(clips[0], method)
            record(A, time.perf_counter() - t0, len(ref))
        sec, n = run_pipeline(clips, runs / "b-fast", 1, FAST)
        record(B_FAST, sec, n, f"({len(clips)} clips)")
        sec, n = run_pipeline(clips, runs / "c-fast", 2, FAST)
        record(C_FAST, sec, n, f"({len(clips)} clips)")
        sec, n = run_pipeline(clips, runs / "b-thread", 1, FAST, scheduler="threads")
        record(B_THREAD, sec, n, f"({len(clips)} clips)")
        sec, n = run_pipeline(clips, runs / "c-thread", 2, FAST, scheduler="threads")
        record(C_THREAD, sec, n, f"({len(clips)} clips)")
    if not args.skip_reference:
        agree_exact = pixel_f1(ref, pipeline_masks(runs / "b-exact", "clip-0"))
        agree_fast = pixel_f1(ref, pipeline_masks(runs / "b-fast", "clip-0"))
    sec, n = run_pipeline(clips, runs / "b-default", 1, {"preset": "default"})
    record(B_DEFAULT, sec, n, f"({len(clips)} clips)")
    for extra in args.clips:
        sec, n = run_pipeline([extra], runs / f"extra-{extra.stem}", 1, FAST)
        record(f"(b) pipeline on {extra.name}", sec, n)
    mem50 = peak_memory_mb(clips[0], runs / "m50", FAST)
    mem200 = peak_memory_mb(long_clip, runs / "m200", FAST)
    cdnet = cdnet_f1(args.cdnet, runs) if args.cdnet else None

    print(f"\n{width}x{height}, {args.frames} OFS frames and 5 queries per clip, this machine "
          f"({os.cpu_count()} cores), best of {args.repeat} for (a), (b) and (c)\n")
    print("| run | s per query frame |\n|---|---:|")
    for name, spq in best.items():
        print(f"| {name} {notes[name]} | {spq:.3f} |")
    print()
    if not args.skip_reference:
        a = best[A]
        print(f"- a/b, paper exact: {a / best[B_EXACT]:.1f}x; pixel F1 of (b) against (a): {agree_exact:.4f}")
        print(f"- a/b, fast superpixels: {a / best[B_FAST]:.1f}x; pixel F1 against (a): {agree_fast:.4f}")
    print(f"- b/c (2 workers over 1, throughput): {best[B_FAST] / best[C_FAST]:.2f}x with worker processes, "
          f"{best[B_THREAD] / best[C_THREAD]:.2f}x with threads")
    print(f"- peak memory of a worker: {mem50:.0f} MB for {args.frames} OFS frames, {mem200:.0f} MB for "
          f"{args.long_frames} ({mem200 / mem50:.2f}x)")
    if cdnet:
        print(f"- F1 against the ground truth of {args.cdnet.name} (quality.py's clips): "
              + ", ".join(f"{k} {v:.4f}" for k, v in cdnet.items())
              + f"; drop of the fast setting {cdnet['exact'] - cdnet['fast']:+.4f}, "
                f"at 1/3 size {cdnet['exact'] - cdnet['fast, SLIC at 1/3 size']:+.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
