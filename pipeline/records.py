"""Stage records: what was computed from what, written atomically after the data.

A result is done when its record exists and holds the expected key; the key is a
content token of the stage's code version, its settings and the keys of its inputs.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from dask.base import tokenize

# Bump a stage's version when its code changes its output.
STAGE_VERSIONS = {"ingest": 5, "background": 2, "vote": 4, "superpixels": 3, "morphology": 1, "instances": 2}
QUERY_STAGES = ("vote", "superpixels", "morphology", "instances")


def stage_key(stage: str, inputs: list[str], settings: dict) -> str:
    return f"{stage}-{tokenize(stage, STAGE_VERSIONS[stage], inputs, settings)}"


def atomic_write_text(path: Path, text: str) -> None:
    """Write a file under a temporary name in its folder, then rename it into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(path: Path, data) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


class Records:
    """The records of one run directory, one JSON file per clip stage (and query)."""

    def __init__(self, run_dir: Path):
        self.root = Path(run_dir) / "records"

    def path(self, clip: str, stage: str, q: int | None = None) -> Path:
        leaf = stage if q is None else f"{stage}-q{q:03d}"
        return self.root / clip / f"{leaf}.json"

    def read(self, clip: str, stage: str, q: int | None = None) -> dict | None:
        try:
            return json.loads(self.path(clip, stage, q).read_text(encoding="utf-8"))
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def is_done(self, clip: str, stage: str, key: str, q: int | None = None) -> bool:
        rec = self.read(clip, stage, q)
        return rec is not None and rec.get("key") == key

    def write(self, clip: str, stage: str, key: str, q: int | None = None, **info) -> None:
        """Record a result; call it only after the result's data is written."""
        self.failure_path(clip, stage, q).unlink(missing_ok=True)
        atomic_write_json(
            self.path(clip, stage, q),
            {"key": key, "stage": stage, "version": STAGE_VERSIONS[stage], "clip": clip, "query": q, **info},
        )

    def failure_path(self, clip: str, stage: str, q: int | None = None) -> Path:
        p = self.path(clip, stage, q)
        return p.with_name(p.stem + ".failed.json")

    def write_failure(self, clip: str, stage: str, key: str, q: int | None, error: str) -> None:
        atomic_write_json(self.failure_path(clip, stage, q), {"key": key, "stage": stage, "query": q, "error": error})

    def read_failure(self, clip: str, stage: str, q: int | None = None) -> dict | None:
        try:
            return json.loads(self.failure_path(clip, stage, q).read_text(encoding="utf-8"))
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def forget_clip(self, clip: str) -> None:
        folder = self.root / clip
        if folder.is_dir():
            for f in folder.glob("*.json"):
                f.unlink(missing_ok=True)

    def forget_after(self, clip: str, stage: str, q: int) -> None:
        """Remove the records of the stages after ``stage`` for query ``q``."""
        for later in QUERY_STAGES[QUERY_STAGES.index(stage) + 1 :]:
            self.path(clip, later, q).unlink(missing_ok=True)
