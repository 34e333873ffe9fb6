"""Pixel precision, recall and F1 of masks against ground truth, with CDnet's rules.

Ground-truth values: 255 positive; 0 and 50 (shadow) negative; 85 (outside the region of
interest) and 170 (unknown, the border of motion) not scored. A plain binary mask (0/255 or
0/1) reads the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

IGNORED = (85, 170)


@dataclass
class Counts:
    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0

    def __iadd__(self, other: "Counts") -> "Counts":
        self.tp += other.tp
        self.fp += other.fp
        self.fn += other.fn
        self.tn += other.tn
        return self

    @property
    def precision(self) -> float:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else float("nan")

    @property
    def recall(self) -> float:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else float("nan")

    @property
    def f1(self) -> float:
        d = 2 * self.tp + self.fp + self.fn
        return 2 * self.tp / d if d else float("nan")

    def as_dict(self) -> dict:
        return {"tp": self.tp, "fp": self.fp, "fn": self.fn, "tn": self.tn,
                "precision": self.precision, "recall": self.recall, "f1": self.f1}


def confusion(pred: np.ndarray, gt: np.ndarray, roi: np.ndarray | None = None) -> Counts:
    """Pixel counts of a predicted mask against a ground-truth image."""
    if pred.shape != gt.shape:
        raise ValueError(f"prediction {pred.shape} and ground truth {gt.shape} differ in shape")
    gt = gt.astype(np.uint8)
    scored = ~np.isin(gt, IGNORED)
    if roi is not None:
        scored &= roi
    positive = np.where(gt == 1, True, gt == 255) if gt.max() <= 1 else gt == 255
    pred = pred.astype(bool)
    return Counts(
        tp=int(np.count_nonzero(pred & positive & scored)),
        fp=int(np.count_nonzero(pred & ~positive & scored)),
        fn=int(np.count_nonzero(~pred & positive & scored)),
        tn=int(np.count_nonzero(~pred & ~positive & scored)),
    )
