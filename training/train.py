"""The paper's schedule: stage 1 (heads, synthetic data), then stage 2 per variant (real, mix, synth)."""

from __future__ import annotations

from pathlib import Path

import torch

from .config import TrainWorkflow
from .data import CocoInstances, collate, mixed_indices
from .engine import load_checkpoint, save_checkpoint, train_one_epoch
from .model import build_model, freeze_backbone, load_matching


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def _datasets(wf: TrainWorkflow, kind: str) -> torch.utils.data.Dataset:
    parts = [CocoInstances(wf.resolve(s.coco), wf.resolve(s.images) if s.images else None)
             for s in getattr(wf.data, kind)]
    return parts[0] if len(parts) == 1 else torch.utils.data.ConcatDataset(parts)


def _loader(dataset, wf: TrainWorkflow, generator: torch.Generator, indices=None):
    if indices is not None:
        dataset = torch.utils.data.Subset(dataset, indices)
    return torch.utils.data.DataLoader(dataset, batch_size=wf.batch_size, shuffle=True, generator=generator,
                                       collate_fn=collate, num_workers=0)


def _run_stage(wf: TrainWorkflow, model, *, name: str, epochs: int, lr: float, data: str, frozen: bool,
               device, out: Path, on_epoch) -> list:
    """Train one stage or variant with a checkpoint per epoch; a finished one is not run again."""
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.SGD(params, lr=lr, momentum=wf.momentum, weight_decay=wf.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda epoch: 1.0)  # the paper's constant rate
    checkpoint = out / name / "checkpoint.pt"
    start, history = 0, []
    if checkpoint.is_file():
        start, history = load_checkpoint(checkpoint, model=model, optimizer=optimizer, scheduler=scheduler)
    generator = torch.Generator().manual_seed(wf.seed * 1000 + start)
    real = _datasets(wf, "real") if data in ("real", "mix") else None
    synth = _datasets(wf, "synth") if data in ("synth", "mix") else None
    for epoch in range(start, epochs):
        if data == "mix":  # as many synthetic images as real ones, drawn anew each epoch
            r, s = mixed_indices(len(real), len(synth), generator)
            dataset = torch.utils.data.ConcatDataset([torch.utils.data.Subset(real, r),
                                                      torch.utils.data.Subset(synth, s)])
            loader = _loader(dataset, wf, generator)
        else:
            loader = _loader(real if data == "real" else synth, wf, generator)
        stats = train_one_epoch(model, optimizer, loader, device, frozen_backbone=frozen,
                                max_iterations=wf.max_iterations)
        scheduler.step()
        history.append({"epoch": epoch + 1, **stats})
        save_checkpoint(checkpoint, model=model, optimizer=optimizer, scheduler=scheduler,
                        settings=wf.model_dump(mode="json"), epoch=epoch + 1, history=history)
        if on_epoch:
            on_epoch(name, epoch + 1, epochs, stats)
    return history


def save_model(path: Path, model, wf: TrainWorkflow, variant: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save({"model": model.state_dict(), "model_settings": wf.model.model_dump(mode="json"),
                "variant": variant, "workflow": wf.name}, tmp)
    tmp.replace(path)


def run_training(wf: TrainWorkflow, *, on_epoch=None) -> dict[str, Path]:
    """Stage 1, then one stage-2 model per variant; returns the model file of each variant."""
    torch.manual_seed(wf.seed)
    device = pick_device(wf.device)
    out = wf.resolve(wf.output)
    m = wf.model
    model = build_model(m.backbone, weights=m.weights and (m.weights if m.weights == "coco" else str(wf.resolve(m.weights))),
                        backbone_weights=str(wf.resolve(m.backbone_weights)) if m.backbone_weights else None,
                        min_size=m.min_size, max_size=m.max_size).to(device)
    freeze_backbone(model, True)
    _run_stage(wf, model, name="stage1", epochs=wf.stage1.epochs, lr=wf.stage1.lr, data=wf.stage1.data,
               frozen=True, device=device, out=out, on_epoch=on_epoch)
    stage1 = {k: v.detach().clone() for k, v in model.state_dict().items()}
    models = {}
    for variant in wf.stage2.variants:
        load_matching(model, stage1)
        freeze_backbone(model, False)
        _run_stage(wf, model, name=f"stage2-{variant}", epochs=wf.stage2.epochs, lr=wf.stage2.lr, data=variant,
                   frozen=False, device=device, out=out, on_epoch=on_epoch)
        models[variant] = out / f"model_{variant}.pt"
        save_model(models[variant], model, wf, variant)
    return models
