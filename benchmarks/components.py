"""Timings behind single choices in the code, side by side in one run (the figures the comments cite).

    python benchmarks/components.py            # 1920x1080, 25 frames for the noise level
    python benchmarks/components.py --size 640x480

Rows: one OFS frame written to and read from zarr raw and with Blosc-lz4 (and the space lz4
saves on camera frames), and as a plain file; the per-pixel median and MAD of
``stages.threshold.noise_level`` against numpy's ``np.median`` over float32; vote counting with
numpy, OpenCV and ``VoteCounter``; the colour BDF with noise limits on interleaved pixels and on
planes; shadow suppression the same two ways; registration's time and error on generated clips
whose camera shake is known, the matching before and now.
Frames are the demo generator's (JPEG, so with a camera's noise and compression).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import zarr
from zarr.codecs import BloscCodec

from pipeline.demo import generate_clip, shake_offsets
from stages.difference import absolute_difference
from stages.registration import Registration
from stages.shadows import _local_correlation, shadow_mask
from stages.threshold import binary_difference, exceeds, exceeds_planes, noise_level, noise_threshold
from stages.voting import VoteCounter


def best(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def interleaved_shadow_mask(query, background, min_ratio=0.4, max_ratio=0.9, max_chroma=0.1, min_correlation=0.3,
                            window=7):
    """``stages.shadows.shadow_mask``'s formula written over the colour axis, as it was."""
    q, b = query.astype(np.float32), background.astype(np.float32)
    sq, sb = q.sum(axis=2) + 1.0, b.sum(axis=2) + 1.0
    ratio = sq / sb
    chroma = np.abs(q / sq[..., None] - b / sb[..., None]).sum(axis=2)
    texture = _local_correlation(sq, sb, window)
    return (ratio >= min_ratio) & (ratio <= max_ratio) & (chroma < max_chroma) & (texture >= min_correlation)


def registration_rows(tmp: Path, width: int, height: int) -> list[tuple[str, str, str]]:
    """Time and translation error of registration on generated clips whose shake is known."""
    methods = {"ORB, 8 levels, every pair cross-checked (before)": {"n_levels": 8, "max_shift": 0.0},
               "ORB, 3 levels, mutual nearest within max_shift 5 % (now)": {}}
    rows = []
    for seed, shake in ((4, 1.5), (5, 3.0)):
        clip = tmp / f"shaky-{seed}"
        frames = 30
        generate_clip(clip, frames=frames, width=width, height=height, seed=seed, shake=shake, shadows=True,
                      image_format="jpg")
        greys = [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in sorted((clip / "input").glob("*.jpg"))]
        offsets = shake_offsets(seed, shake, frames)
        truth = offsets[0] - offsets[1:]  # the translation that maps frame t onto frame 0
        for name, kw in methods.items():
            reg = Registration(greys[0], **kw)
            found = []
            seconds = best(lambda: found.__setitem__(slice(None), [reg.motion(g) for g in greys[1:]]), 3)
            error = np.linalg.norm(np.array([m[:, 2] for m in found]) - truth, axis=1)
            rows.append((f"registration, shake {shake} px: {name}", f"{seconds / (frames - 1) * 1e3:.1f} ms",
                         f"translation error mean {error.mean():.2f}, max {error.max():.2f} px"))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--frames", type=int, default=25)
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    cv2.setNumThreads(1)  # as inside the pipeline's tasks
    zarr.config.set({"array.write_empty_chunks": True})
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        clip = Path(tmp) / "clip"
        generate_clip(clip, frames=args.frames, width=width, height=height, seed=1, image_format="jpg")
        frames = np.stack([cv2.imread(str(f), cv2.IMREAD_COLOR_RGB) for f in sorted((clip / "input").glob("*.jpg"))])
        codecs = {"raw": None, "Blosc-lz4": BloscCodec(cname="lz4", clevel=5, shuffle="shuffle")}
        arrays, times = {}, {name: [[], []] for name in codecs}
        for name, codec in codecs.items():
            group = zarr.open_group(Path(tmp) / f"{name}.zarr", mode="w")
            arrays[name] = group.create_array("ofs", shape=frames.shape, chunks=(1, *frames.shape[1:]),
                                              dtype="uint8", compressors=codec, fill_value=0)
        for _ in range(3):  # interleaved, so that a slow spell of the machine hits both
            for name, arr in arrays.items():
                times[name][0].append(best(lambda: [arr.__setitem__(i, f) for i, f in enumerate(frames)], 1))
                times[name][1].append(best(lambda: [arr[i] for i in range(len(frames))], 1))
        for name in codecs:
            write, read = (min(t) / len(frames) for t in times[name])
            stored = sum(p.stat().st_size for p in (Path(tmp) / f"{name}.zarr" / "ofs" / "c").rglob("*") if p.is_file())
            rows.append((f"OFS frame to zarr, {name}: write / read", f"{write * 1e3:.1f} / {read * 1e3:.1f} ms",
                         f"{stored / frames.nbytes:.2f} of the raw size"))

        plain = Path(tmp) / "plain"
        plain.mkdir()

        def write_files():
            for i, f in enumerate(frames):
                (plain / f"{i}.raw").write_bytes(f.tobytes())

        def read_files():
            for i in range(len(frames)):
                np.frombuffer((plain / f"{i}.raw").read_bytes(), np.uint8).reshape(frames.shape[1:])

        write_files()
        t_write, t_read = (best(f, 3) / len(frames) for f in (write_files, read_files))
        rows.append(("the same frame as a plain file: write / read", f"{t_write * 1e3:.1f} / {t_read * 1e3:.1f} ms",
                     "zarr's own cost is the difference"))

        def numpy_noise():
            band = frames.astype(np.float32)
            med = np.median(band, axis=0)
            return np.median(np.abs(band - med), axis=0), med

        ours = best(lambda: noise_level(frames, per_channel=True, return_median=True), 3)
        plain = best(numpy_noise, 1)
        mad, med = numpy_noise()
        sigma, median = noise_level(frames, per_channel=True, return_median=True)
        same = np.allclose(sigma, 1.4826 * mad, rtol=1e-6) and np.array_equal(median, np.round(med))
        rows.append((f"median + MAD of {len(frames)} frames, np.median float32", f"{plain:.2f} s", ""))
        rows.append(("the same, noise_level (uint8 sorting network)", f"{ours:.2f} s",
                     f"{plain / ours:.0f}x; equal to numpy's: {same}"))
        clipped = best(lambda: noise_level(frames, per_channel=True, return_median=True, clip=3.0), 3)
        rows.append(("noise_level with clip=3 (3 rounds)", f"{clipped:.2f} s", ""))

        grey = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
        bdfs = [binary_difference(cv2.absdiff(grey[0], g), 1.0) for g in grey[1:]]

        def numpy_votes():
            count = np.zeros(grey[0].shape, np.uint16)
            for b in bdfs:
                np.add(count, b.view(np.uint8), out=count)
            return count

        def opencv_votes():
            count = np.zeros(grey[0].shape, np.uint16)
            for b in bdfs:
                cv2.add(count, b.view(np.uint8), dst=count, dtype=cv2.CV_16U)
            return count

        def counter_votes():
            counter = VoteCounter(grey[0].shape)
            for b in bdfs:
                counter.add(b)
            return counter.count

        t_np, t_cv, t_counter = (best(f, 5) / len(bdfs) for f in (numpy_votes, opencv_votes, counter_votes))
        same = np.array_equal(numpy_votes(), counter_votes())
        rows.append(("vote count += BDF: numpy uint16 / OpenCV uint16 / VoteCounter (uint8 partial)",
                     f"{t_np * 1e3:.2f} / {t_cv * 1e3:.2f} / {t_counter * 1e3:.2f} ms",
                     f"VoteCounter {t_np / t_counter:.1f}x numpy; equal: {same}"))

        limit = noise_threshold(noise_level(frames, per_channel=True), 4.0, 12.0)
        query, others = frames[0], frames[1:]
        limit_planes, query_planes = cv2.split(limit), cv2.split(query)

        def pixel_bdfs():
            return [exceeds(absolute_difference(query, o, per_channel=True), limit) for o in others]

        def plane_bdfs():  # one split per OFS frame, shared by a clip's queries (5 here)
            out = []
            for o in others:
                if len(out) % 5 == 0:
                    planes = cv2.split(o)
                out.append(exceeds_planes(query_planes, planes, limit_planes))
            return out

        def plane_bdfs_split_each():
            return [exceeds_planes(query_planes, cv2.split(o), limit_planes) for o in others]

        t_pixel, t_plane, t_split = (best(f, 5) / len(others) for f in (pixel_bdfs, plane_bdfs, plane_bdfs_split_each))
        same = all(np.array_equal(a, b) for a, b in zip(pixel_bdfs(), plane_bdfs_split_each()))
        rows.append(("colour BDF with noise limits: exceeds on (H, W, 3) / exceeds_planes "
                     "(split once per frame, 5 queries) / (split every time)",
                     f"{t_pixel * 1e3:.2f} / {t_plane * 1e3:.2f} / {t_split * 1e3:.2f} ms",
                     f"{t_pixel / t_plane:.1f}x; equal: {same}"))

        background = np.median(frames, axis=0).astype(np.uint8)
        shade = np.clip(frames[0] * np.float32(0.6), 0, 255).astype(np.uint8)  # a frame in shadow: most pixels pass
        t_formula = best(lambda: interleaved_shadow_mask(shade, background), 3)
        t_planes = best(lambda: shadow_mask(shade, background), 3)
        same = np.array_equal(interleaved_shadow_mask(shade, background), shadow_mask(shade, background))
        rows.append(("shadow_mask on a whole frame: numpy over (H, W, 3) / per channel plane",
                     f"{t_formula * 1e3:.0f} / {t_planes * 1e3:.0f} ms", f"{t_formula / t_planes:.1f}x; equal: {same}"))

        rows += registration_rows(Path(tmp), width, height)

    print(f"\n{width}x{height}, best of several timings, one core\n")
    print("| what | time | note |\n|---|---:|---|")
    for what, t, note in rows:
        print(f"| {what} | {t} | {note} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
