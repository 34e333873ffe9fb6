"""The zarr v3 store of a run: per clip the OFS stack and, per query frame, each step's result."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import zarr
from zarr.codecs import BloscCodec

from stages.registration import apply_motion

STORE_NAME = "store.zarr"

# name -> dtype of the per-query stacks (Q, H, W), one query per chunk
QUERY_ARRAYS = {
    "vote": "uint16",
    "voted": "bool",
    "superpixels": "int32",
    "superpixel_mask": "bool",
    "mask": "bool",
    "instances": "int32",
}


# Write every chunk, empty or not: zarr's test for an all-fill chunk costs 30 ms on a 1080p frame,
# three times the write itself, and nothing here infers "done" from which chunks exist. zarr keeps
# this per opened array and forgets it on reopening (zarr.open_array ignores `config`), so it is
# set for the process, in every process that imports the store (workers included).
zarr.config.set({"array.write_empty_chunks": True})


def compressor():
    # lz4 compresses and decompresses a 1080p frame in a few milliseconds (zstd takes 4x longer)
    return BloscCodec(cname="lz4", clevel=5, shuffle="shuffle")


# Decoded camera frames do not compress: lz4 keeps 0.99 of a 1080p frame's size and doubles the
# time to write it (benchmarks/components.py); the OFS is stored raw. The per-query
# masks and labels compress many times over and keep lz4.
OFS_COMPRESSORS = None


def store_path(run_dir: Path) -> Path:
    return Path(run_dir) / STORE_NAME


def open_store(run_dir: Path, mode: str = "r+") -> zarr.Group:
    return zarr.open_group(store_path(run_dir), mode=mode)


def clip_group(run_dir: Path, clip: str, mode: str = "r+") -> zarr.Group:
    return zarr.open_group(store_path(run_dir) / "clips" / clip, mode=mode)


def init_store(run_dir: Path, attrs: dict) -> None:
    """Create the run's root group and its ``clips`` group, before any task runs.

    Tasks then only (re)create their own clip's group, so that no two tasks write one
    metadata document.
    """
    root = zarr.open_group(store_path(run_dir), mode="a")
    root.attrs.update(attrs)
    root.require_group("clips")


def create_clip(run_dir: Path, clip: str, n_ofs: int, height: int, width: int, n_queries: int) -> zarr.Group:
    """(Re)create a clip's arrays; every earlier result of the clip is dropped."""
    group = zarr.open_group(store_path(run_dir) / "clips" / clip, mode="w")
    group.create_array(
        "ofs",
        shape=(n_ofs, height, width, 3),
        chunks=(1, height, width, 3),
        dtype="uint8",
        compressors=OFS_COMPRESSORS,
        fill_value=0,
    )
    for name, dtype in QUERY_ARRAYS.items():
        group.create_array(
            name,
            shape=(n_queries, height, width),
            chunks=(1, height, width),
            dtype=dtype,
            compressors=compressor(),
            fill_value=0,
        )
    return group


def write_clip_image(group: zarr.Group, name: str, noise: np.ndarray) -> None:
    """A per-clip image (noise level, background), one chunk."""
    arr = group.create_array(name, shape=noise.shape, chunks=noise.shape, dtype=noise.dtype,
                             compressors=compressor(), fill_value=0.0, overwrite=True)
    arr[:] = noise


def frame_motion(group: zarr.Group, j: int, motions: list | None = None) -> np.ndarray | None:
    """The (2, 3) affine that registers OFS frame ``j`` to the first frame, or None (no motion)."""
    motions = group.attrs.get("ofs_motion") if motions is None else motions
    m = motions[j] if motions else None
    return None if m is None else np.float32(m).reshape(2, 3)


def ofs_frame(group: zarr.Group, j: int, motions: list | None = None) -> np.ndarray:
    """OFS frame ``j`` registered to the first frame (the stored frames are the source's own).

    ``motions``, the clip's ``ofs_motion`` attribute, saves reading it for every frame.
    """
    frame = group["ofs"][j]
    m = frame_motion(group, j, motions)
    return frame if m is None else apply_motion(frame, m)


def read_query(group: zarr.Group, name: str, q: int) -> np.ndarray:
    return group[name][q]


def write_query(group: zarr.Group, name: str, q: int, value: np.ndarray) -> None:
    group[name][q] = value
