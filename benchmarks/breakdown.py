"""Where the time of one worker goes: seconds per clip in each step, one process, synchronous.

    python benchmarks/breakdown.py                    # speed.py's 1920x1080 clips, paper + fast superpixels
    python benchmarks/breakdown.py --preset default
    python benchmarks/breakdown.py --exact            # the paper's SLIC on the whole frame

The clips are speed.py's (made there when missing, in the same work folder). The pipeline runs
with the synchronous scheduler, and the functions below are wrapped with a timer for the run; a
row's time includes the rows it calls (decoding is part of ingest, reading frames part of the
vote), so the rows do not add up to the total.
"""

from __future__ import annotations

import argparse
import functools
import shutil
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import zarr.core.array  # noqa: E402

import stages.superpixels  # noqa: E402
from pipeline import export, run, sources, store, tasks  # noqa: E402
from speed import FAST, ensure_clip, workflow  # noqa: E402

TOTAL: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)

TIMED = [  # (module or class, function, row)
    (tasks, "run_ingest", "ingest (decode, store, registration)"),
    (sources.cv2, "imread", "  cv2.imread (the OFS; also the ground truth, when scoring)"),
    (tasks.Registration, "motion", "  registration (one frame against the first)"),
    (tasks, "run_background", "background and noise level"),
    (tasks, "run_votes", "vote pass (all queries of a clip)"),
    (store, "ofs_frame", "  reading OFS frames (and registering them)"),
    (tasks._QueryVote, "add", "  ADF, BDF and count (one OFS frame, one query)"),
    (tasks, "_suppress_shadows", "  shadow suppression"),
    (stages.superpixels, "_slic", "SLIC (scikit-image)"),
    (tasks, "superpixel_mask", "superpixel rule"),
    (tasks, "morphological_filter", "morphology"),
    (tasks, "label_instances", "instances"),
    (store, "write_query", "per-query results written to zarr"),
    (zarr.core.array.Array, "__setitem__", "all zarr writes"),
    (zarr.core.array.Array, "__getitem__", "all zarr reads"),
    (export, "export_clip", "export (query images, masks, RLE)"),
    (run, "_evaluate_clip", "scoring against the ground truth"),
]


def timed(owner, name: str, row: str) -> None:
    fn = getattr(owner, name)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            TOTAL[row] += time.perf_counter() - t0
            CALLS[row] += 1

    setattr(owner, name, wrapper)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--clips", type=int, default=4)
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--exact", action="store_true", help="without the fast superpixel setting")
    ap.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "dynlabel-speed")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    data = args.work / f"{width}x{height}"
    clips = [ensure_clip(data / f"clip-{k}", args.frames, width, height, 100 + k) for k in range(args.clips)]
    extra = {"preset": args.preset, **({} if args.exact else FAST)}
    for owner, name, row in TIMED:  # the tasks import these names, so they are wrapped where the tasks look
        timed(owner, name, row)
    out = args.work / "runs" / "breakdown"
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    summary = run.run_workflow(workflow(clips, out, extra), scheduler="synchronous")
    seconds = time.perf_counter() - t0
    if summary.failed:
        raise SystemExit(f"pipeline failed: {[c.error for c in summary.failed]}")
    queries = sum(c.queries for c in summary.clips)
    n = len(clips)
    print(f"\n{width}x{height}, {args.frames} OFS frames, {queries // n} queries a clip, settings {extra}; "
          "one process\n")
    print(f"total: {seconds / n:.3f} s per clip, {seconds / queries:.3f} s per query frame\n")
    print("| step | s per clip | calls per clip |\n|---|---:|---:|")
    for _, _, row in TIMED:
        if CALLS[row]:
            print(f"| {row} | {TOTAL[row] / n:.3f} | {CALLS[row] / n:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
