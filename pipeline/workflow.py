"""Workflow files: YAML read with a safe loader, validated by pydantic, merged onto a preset."""

from __future__ import annotations

import difflib
import os
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import WorkflowError
from .presets import PRESETS
from .settings import METHOD_SECTIONS, MethodSettings


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ClipSpec(_Strict):
    """One entry of ``clips:``: a video file, an image folder, or a glob of either."""

    path: str
    name: str | None = Field(None, description="clip name; default: the file or folder name")
    start: int = Field(0, ge=0, description="first source frame (0-based)")
    stop: int | None = Field(None, ge=1, description="source frame to stop before")
    segment: int | None = Field(None, ge=2, description="cut the range into clips of this many source frames")
    ground_truth: str | None = Field(
        None, description="folder of ground-truth masks (CDnet layout is found by itself)"
    )

    @model_validator(mode="after")
    def _range(self):
        if self.stop is not None and self.stop <= self.start:
            raise ValueError(f"`stop` ({self.stop}) must be greater than `start` ({self.start})")
        return self


class Resize(_Strict):
    width: int | None = Field(None, ge=16)
    height: int | None = Field(None, ge=16)
    scale: float | None = Field(None, gt=0, le=4)

    @model_validator(mode="after")
    def _one(self):
        if self.scale is not None and (self.width or self.height):
            raise ValueError("give `scale` or `width`/`height`, not both")
        if self.scale is None and not (self.width or self.height):
            raise ValueError("give `scale`, `width` or `height`")
        return self


class Split(_Strict):
    val_fraction: float = Field(0.2, gt=0, lt=1)
    seed: int = 0


class ExportSettings(_Strict):
    category: str = Field("dynamic", min_length=1)
    image_format: Literal["jpg", "png"] = "jpg"
    jpeg_quality: int = Field(95, ge=50, le=100)
    polygons: bool = False
    split: Split | None = None


class DemoSettings(_Strict):
    """Generate demo clips (CDnet layout) into ``directory`` when they are missing."""

    directory: str = "../data/demo"
    clips: int = Field(3, ge=1, le=50)
    frames: int = Field(90, ge=10)
    width: int = Field(320, ge=64)
    height: int = Field(240, ge=48)
    seed: int = 0
    shadows: bool = Field(False, description="objects cast shadows (ground truth 50)")
    shake: float = Field(0.0, ge=0, le=20, description="camera shake, pixels (standard deviation per frame)")


class Workflow(_Strict):
    name: str = Field("run", min_length=1)
    output: str = "../runs/run"
    preset: Literal[tuple(PRESETS)] = "default"  # type: ignore[valid-type]
    clips: list[ClipSpec] = Field(min_length=1)
    resize: Resize | None = None
    export: ExportSettings = ExportSettings()
    demo: DemoSettings | None = None
    method: MethodSettings
    source: str = Field("", exclude=True)

    @property
    def base_dir(self) -> Path:
        return Path(self.source).resolve().parent if self.source else Path.cwd()

    def resolve(self, path: str) -> Path:
        """A path of the workflow file, relative to the file's folder."""
        p = Path(path).expanduser()
        return Path(os.path.normpath(p if p.is_absolute() else self.base_dir / p))


_TOP_FIELDS = [f for f in Workflow.model_fields if f not in ("method", "source")]


def _deep_merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _model_fields(loc: tuple) -> list[str]:
    """Names valid at the parent of an error location, for 'did you mean'."""
    model: Any = Workflow
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part) if hasattr(model, "model_fields") else None
        if field is None:
            return []
        ann = field.annotation
        args = getattr(ann, "__args__", ())
        candidates = [ann, *args]
        model = next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)
        if model is None:
            return []
    return list(model.model_fields)


def _format_error(err: dict) -> str:
    loc = tuple(err["loc"])
    field = ".".join(str(p) for p in loc) or "(top level)"
    if err["type"] == "extra_forbidden":
        names = _model_fields(loc)
        if loc and loc[0] == "method":
            field = ".".join(str(p) for p in loc[1:])
        if len(loc) == 1:
            names = names + list(METHOD_SECTIONS)
        close = difflib.get_close_matches(str(loc[-1]), [n for n in names if n != "source"], n=1)
        hint = f"; did you mean `{close[0]}`?" if close else ""
        return f"{field}: unknown key{hint}"
    if loc and loc[0] == "method":
        field = ".".join(str(p) for p in loc[1:]) or "method"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    elif isinstance(err.get("input"), (int, float, str, bool)) and err["type"] != "missing":
        msg = f"{msg} (got {err['input']!r})"
    return f"{field}: {msg}"


def parse_workflow(data: Any, source: str | Path = "<workflow>") -> Workflow:
    """Validate a workflow mapping; raise :class:`WorkflowError` with one line per problem."""
    if not isinstance(data, dict):
        raise WorkflowError(source, ["the file must hold a mapping of settings"])
    data = dict(data)
    preset = data.get("preset", "default")
    if preset not in PRESETS:
        close = difflib.get_close_matches(str(preset), list(PRESETS), n=1)
        hint = f"; did you mean `{close[0]}`?" if close else f"; use one of {', '.join(PRESETS)}"
        raise WorkflowError(source, [f"preset: unknown preset {preset!r}{hint}"])
    method = {}
    for section in METHOD_SECTIONS:
        if section in data:
            method[section] = data.pop(section)
    if "method" in data:
        raise WorkflowError(source, ["method: put the sections (ofs, tfs, voting, ...) at the top level"])
    problems = []
    for section, value in method.items():
        if not isinstance(value, dict):
            problems.append(f"{section}: must be a mapping of settings")
    if problems:
        raise WorkflowError(source, problems)
    ofs = method.get("ofs", {})
    if ofs.get("fps") is not None and "every" not in ofs:  # a rate in frames per second replaces the step
        method["ofs"] = {**ofs, "every": None}
    data["method"] = _deep_merge(PRESETS[preset], method)
    data["source"] = str(source)
    try:
        return Workflow.model_validate(data)
    except ValidationError as exc:
        raise WorkflowError(source, [_format_error(e) for e in exc.errors()]) from None


def load_workflow(path: str | Path) -> Workflow:
    """Read and validate a workflow file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise WorkflowError(path, ["no such workflow file"]) from None
    except OSError as exc:
        raise WorkflowError(path, [f"cannot read: {exc.strerror}"]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark else ""
        raise WorkflowError(path, [f"{where}not valid YAML ({getattr(exc, 'problem', exc)})"]) from None
    return parse_workflow(data, path)
