"""Mask quality of the presets and variants on CDnet-layout footage, as one table.

    python benchmarks/quality.py                      # ../shared/data/cdnet-highway-dev
    python benchmarks/quality.py PATH [PATH ...]      # any CDnet-layout folders
    python benchmarks/quality.py --variants default,paper

Each folder is cut into clips of ``--segment`` source frames over its temporal ROI
(temporalROI.txt), every ``--every``-th frame in the OFS, 5 queries per clip, and scored
with CDnet's rules (ROI.bmp; GT 170 and 85 ignored; shadow 50 negative).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from pipeline.evaluate import evaluate
from pipeline.run import run_workflow
from pipeline.workflow import parse_workflow

ROOT = Path(__file__).resolve().parents[1]
DEV = ROOT.parent / "shared" / "data" / "cdnet-highway-dev"

VARIANTS: dict[str, dict] = {
    "paper": {"preset": "paper"},
    # the authors' stride sampling (idx[2:N-2:10]) gives 4 queries in the 39-frame second clip
    "authors": {"preset": "authors", "tfs": {"count": 4}},
    "default": {"preset": "default"},
    "default: grey": {"preset": "default", "difference": {"intensity": "grey"}},
    "default: mean+std threshold": {"preset": "default", "threshold": {"method": "mean_std"}},
    "default: superpixels 5 %": {"preset": "default", "superpixels": {"enabled": True}},
    "default: superpixels 50 %": {"preset": "default", "superpixels": {"enabled": True, "n_segments": 1000,
                                                                        "min_fraction": 0.5}},
    "default: no stabilisation": {"preset": "default", "ofs": {"stabilize": False}},
    "default: noise_k 3": {"preset": "default", "threshold": {"noise_k": 3.0}},
    "default: noise_k 4": {"preset": "default", "threshold": {"noise_k": 4.0}},
    "default: noise_k 6": {"preset": "default", "threshold": {"noise_k": 6.0}},
    "default: plain MAD": {"preset": "default", "threshold": {"noise_clip": 0.0}},
    "default: max_level 255 (no cap)": {"preset": "default", "threshold": {"max_level": 255.0}},
    "default: noise_k 4, max_level 255 (the previous default)": {"preset": "default", "threshold": {
        "noise_k": 4.0, "max_level": 255.0}},
    "default: noise_k 4, max_level 64": {"preset": "default", "threshold": {"noise_k": 4.0, "max_level": 64.0}},
    "default: max_level 32": {"preset": "default", "threshold": {"max_level": 32.0}},
    "default: max_level 64": {"preset": "default", "threshold": {"max_level": 64.0}},
    "default: max_level 96": {"preset": "default", "threshold": {"max_level": 96.0}},
    "default: plain MAD, noise_k 3 (the first default)": {"preset": "default", "threshold": {
        "noise_clip": 0.0, "noise_k": 3.0, "max_level": 255.0}},
    "paper: colour": {"preset": "paper", "difference": {"intensity": "colour"}},
    # speed.py's fast setting is max_side 640, which leaves 320x240 frames as they are: here the
    # same third of the size as at 1080p, a harsher test
    "paper: fast superpixels (SLIC at 1/3 size, around the voted mask)": {
        "preset": "paper", "superpixels": {"scale": 1 / 3, "region": "voted"}},
    "paper: SLIC at half scale": {"preset": "paper", "superpixels": {"scale": 0.5}},
    "paper: SLIC around the voted mask": {"preset": "paper", "superpixels": {"region": "voted"}},
    "default: no shadow suppression": {"preset": "default", "shadows": {"enabled": False}},
    "default: shadows, chroma 0.04": {"preset": "default", "shadows": {"max_chroma": 0.04}},
    "default: shadows, no texture test": {"preset": "default", "shadows": {"min_correlation": -1.0}},
}


def temporal_roi(folder: Path) -> tuple[int, int]:
    path = folder / "temporalROI.txt"
    if path.is_file():
        a, b = (int(v) for v in path.read_text().split()[:2])
        return a, b
    n = len(list((folder / "input").glob("*")))
    return 1, n


def score(folder: Path, variant: dict, work: Path, segment: int, every: int) -> dict:
    first, last = temporal_roi(folder)
    data = {
        "name": folder.name,
        "output": str(work),
        "clips": [{"path": str(folder), "start": first - 1, "stop": last, "segment": segment}],
        "ofs": {"every": every},
    }
    for key, value in variant.items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    summary = run_workflow(parse_workflow(data, f"<{folder.name}>"))
    if summary.failed:
        raise SystemExit(f"{folder}: {[c.error for c in summary.failed]}")
    return evaluate(work, folder, "cdnet")["overall"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="*", type=Path)
    ap.add_argument("--variants", help="comma-separated names (default: all)")
    ap.add_argument("--segment", type=int, default=300)
    ap.add_argument("--every", type=int, default=6)
    args = ap.parse_args(argv)
    folders = args.folders or [DEV]
    for f in folders:
        if not (f / "input").is_dir():
            ap.error(f"{f}: not a CDnet-layout folder (no input/)")
    names = args.variants.split(",") if args.variants else list(VARIANTS)
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        ap.error(f"unknown variant {unknown[0]!r}; known: {', '.join(VARIANTS)}")
    print("| data | variant | frames | precision | recall | F1 | mean frame F1 |")
    print("|---|---|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for folder in folders:
            for k, name in enumerate(names):
                s = score(folder, VARIANTS[name], Path(tmp) / f"{folder.name}-{k}", args.segment, args.every)
                print(f"| {folder.name} | {name} | {s['frames']} | {s['precision']:.3f} | {s['recall']:.3f} | "
                      f"{s['f1']:.3f} | {s['mean_frame_f1']:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
