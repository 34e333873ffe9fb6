"""One epoch of training, and checkpoints that resume where they stopped."""

from __future__ import annotations

import math
import os
import time
from collections import defaultdict
from pathlib import Path

import torch

from .model import freeze_backbone


def train_one_epoch(model, optimizer, loader, device, *, frozen_backbone: bool = False,
                    max_iterations: int | None = None, clip_norm: float = 10.0) -> dict:
    """Train over ``loader`` once; returns the mean of every loss term, the total and the seconds."""
    model.train()
    if frozen_backbone:
        freeze_backbone(model, True)
    sums: dict = defaultdict(float)
    n = 0
    t0 = time.perf_counter()
    for images, targets in loader:
        images = [i.to(device) for i in images]
        targets = [{k: (v.to(device) if torch.is_tensor(v) else v) for k, v in t.items()} for t in targets]
        losses = model(images, targets)
        loss = sum(losses.values())
        if not math.isfinite(loss.item()):
            raise FloatingPointError(f"the loss is {loss.item()} ({ {k: v.item() for k, v in losses.items()} }); "
                                     "lower the learning rate")
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_([p for p in model.parameters() if p.requires_grad], clip_norm)
        optimizer.step()
        for k, v in losses.items():
            sums[k] += v.item()
        sums["loss"] += loss.item()
        n += 1
        if max_iterations and n >= max_iterations:
            break
    out = {k: v / max(n, 1) for k, v in sums.items()}
    out["seconds"] = time.perf_counter() - t0
    out["iterations"] = n
    return out


def save_checkpoint(path: Path, *, model, optimizer, scheduler, settings: dict, epoch: int, history: list) -> None:
    """Model, optimizer, scheduler, settings and epoch, written under a temporary name and renamed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save({"model": model.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
                "settings": settings, "epoch": epoch, "history": history}, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path, *, model, optimizer, scheduler) -> tuple[int, list]:
    """Restore a checkpoint into the objects; returns the epochs done and their history."""
    state = torch.load(path, map_location="cpu", weights_only=False)
    model.load_state_dict(state["model"])
    optimizer.load_state_dict(state["optimizer"])
    scheduler.load_state_dict(state["scheduler"])
    return int(state["epoch"]), list(state.get("history", []))
