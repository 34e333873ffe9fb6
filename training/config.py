"""Training workflow files (YAML): data, model, and the paper's two-stage schedule as defaults."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from pipeline.errors import WorkflowError
from pipeline.workflow import _format_error


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CocoSource(_Strict):
    coco: str = Field(description="COCO instances JSON")
    images: str | None = Field(None, description="folder the file names are relative to (default: the JSON's)")


class DataSettings(_Strict):
    real: list[CocoSource] = []
    synth: list[CocoSource] = []


class ModelSettings(_Strict):
    backbone: Literal["resnet50", "resnet34", "resnet18"] = "resnet50"
    weights: str | None = Field(None, description="detector weights file, or `coco` (torchvision, online)")
    backbone_weights: str | None = Field(None, description="ResNet weights file for the backbone")
    min_size: int = Field(800, ge=32)
    max_size: int = Field(1333, ge=32)


class Stage1(_Strict):
    """Heads only (backbone frozen), on synthetic data."""

    epochs: int = Field(50, ge=0)
    lr: float = Field(1e-3, gt=0)
    data: Literal["synth", "real"] = "synth"


class Stage2(_Strict):
    """All layers, from stage 1's weights, one model per variant."""

    epochs: int = Field(50, ge=0)
    lr: float = Field(1e-4, gt=0)
    variants: list[Literal["real", "mix", "synth"]] = ["real", "mix", "synth"]


class TrainWorkflow(_Strict):
    name: str = "train"
    output: str = "../runs/train"
    data: DataSettings
    model: ModelSettings = ModelSettings()
    stage1: Stage1 = Stage1()
    stage2: Stage2 = Stage2()
    batch_size: int = Field(2, ge=1)
    momentum: float = Field(0.9, ge=0, lt=1)
    weight_decay: float = Field(1e-4, ge=0)
    max_iterations: int | None = Field(None, ge=1, description="cap on iterations per epoch (quick runs)")
    seed: int = 0
    device: str = Field("auto", description="auto (a GPU when present), cpu, cuda, cuda:1 ...")
    source: str = Field("", exclude=True)

    @model_validator(mode="after")
    def _data_for_the_schedule(self):
        needs = {self.stage1.data} if self.stage1.epochs else set()
        for v in self.stage2.variants if self.stage2.epochs else []:
            needs |= {"real", "synth"} if v == "mix" else {v}
        for kind in sorted(needs):
            if not getattr(self.data, kind):
                raise ValueError(f"the schedule trains on `{kind}` data but data.{kind} lists no COCO file")
        return self

    def resolve(self, path: str) -> Path:
        p = Path(path).expanduser()
        base = Path(self.source).resolve().parent if self.source else Path.cwd()
        return p if p.is_absolute() else base / p


def load_train_workflow(path: str | Path) -> TrainWorkflow:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise WorkflowError(path, ["no such workflow file"]) from None
    except yaml.YAMLError as exc:
        raise WorkflowError(path, [f"not valid YAML ({exc})"]) from None
    if not isinstance(data, dict):
        raise WorkflowError(path, ["the file must hold a mapping of settings"])
    try:
        wf = TrainWorkflow.model_validate({**data, "source": str(path)})
    except ValidationError as exc:
        raise WorkflowError(path, [_format_error(e) for e in exc.errors()]) from None
    missing = [f"data.{k}: no such file: {wf.resolve(s.coco)}" for k in ("real", "synth")
               for s in getattr(wf.data, k) if not wf.resolve(s.coco).is_file()]
    if missing:
        raise WorkflowError(path, missing)
    return wf
