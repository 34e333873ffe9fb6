"""Typed settings of every step; the fields mirror the keyword arguments of :mod:`stages`.

The defaults are the ``paper`` preset. Sizes in pixels (kernel sizes, areas, sigma)
are meant at :class:`Scaling`'s reference resolution and are scaled with the frame
size unless ``scaling.enabled`` is false.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class OFSSettings(_Strict):
    """Which source frames become the OFS."""

    every: int | None = Field(6, ge=1, description="keep every n-th source frame")
    fps: float | None = Field(None, gt=0, description="or keep about this many frames per second")
    max_frames: int | None = Field(None, ge=2, description="stop after this many OFS frames")
    stabilize: bool = Field(False, description="register every OFS frame to the first (rotation, scale, translation)")
    max_shift: float = Field(0.05, ge=0, le=1, description="largest camera motion registration searches, as a "
                             "fraction of the frame's longer side; 0: any (slower, and can lock onto a large vehicle)")
    noise_frames: int = Field(25, ge=3, description="OFS frames, evenly spaced, behind the per-pixel noise level")

    @model_validator(mode="after")
    def _one_rate(self):
        if self.every is not None and self.fps is not None:
            raise ValueError("give one of `every` and `fps`, not both (set `every: null` to use fps)")
        if self.every is None and self.fps is None:
            raise ValueError("give one of `every` and `fps`")
        return self


class TFSSettings(_Strict):
    """How the query frames are sampled from an OFS (see :func:`stages.sampling.sample_tfs`)."""

    count: int = Field(5, ge=1)
    method: Literal["even", "random", "stride"] = "even"
    seed: int = 0
    start: int = Field(2, ge=0)
    step: int = Field(10, ge=1)
    margin: int = Field(2, ge=0)


class DifferenceSettings(_Strict):
    intensity: Literal["grey", "colour"] = "grey"


class ThresholdSettings(_Strict):
    method: Literal["mean_std", "noise"] = Field(
        "mean_std", description="mean_std: the paper's mean + k x std of each ADF; noise: per pixel, noise_k x its noise"
    )
    k: float = Field(1.0, ge=0, description="BDF threshold: mean + k x std of each ADF")
    noise_k: float = Field(3.0, ge=0, description="with method noise: multiple of the pixel's noise level")
    min_level: float = Field(12.0, ge=0, le=255, description="with method noise: smallest difference that counts")
    max_level: float = Field(255.0, ge=0, le=255, description="with method noise: largest limit, a difference above "
                             "it always counts (255: a pixel whose limit reaches 255 can never be dynamic)")
    noise_clip: float = Field(0.0, ge=0, description="with method noise: 0 plain MAD; else sigma-clip the "
                              "deviations at this multiple, so that traffic does not raise the noise level")


class VotingSettings(_Strict):
    tau_c: float = Field(0.65, gt=0, le=1, description="dynamic where votes > tau_c x |BDF|")


class ShadowSettings(_Strict):
    """Shadow suppression after the vote (see :func:`stages.shadows.shadow_mask`)."""

    enabled: bool = False
    min_ratio: float = Field(0.4, gt=0, lt=1)
    max_ratio: float = Field(0.9, gt=0, le=1)
    max_chroma: float = Field(0.1, gt=0)
    min_correlation: float = Field(0.3, ge=-1, le=1)
    window: int = Field(7, ge=3, description="pixels at the reference resolution")

    @model_validator(mode="after")
    def _order(self):
        if self.min_ratio >= self.max_ratio:
            raise ValueError(f"`min_ratio` ({self.min_ratio}) must be below `max_ratio` ({self.max_ratio})")
        return self


def _odd_or_zero(value: int, name: str) -> int:
    if value < 0 or (value and value % 2 == 0):
        raise ValueError(f"`{name}` must be odd (or 0 for none), got {value}")
    return value


class SuperpixelSettings(_Strict):
    enabled: bool = True
    n_segments: int = Field(400, ge=1)
    compactness: float = Field(10.0, gt=0)
    sigma: float = Field(1.0, ge=0, description="pixels at the reference resolution")
    max_num_iter: int = Field(10, ge=1)
    scale: float = Field(1.0, gt=0, le=1, description="run SLIC at this fraction of the frame size (faster)")
    max_side: int | None = Field(None, ge=16, description="run SLIC on the frame shrunk to at most this longer side")
    region: Literal["frame", "voted"] = Field("frame", description="voted: SLIC only on boxes around the voted mask")
    region_margin: float = Field(2.0, ge=0, description="with region voted: growth of each box, in superpixel widths")
    min_fraction: float = Field(0.05, ge=0, lt=1)
    fill_holes: bool = True
    fill_holes_before: bool = False
    opening_size: int = Field(0, description="odd, pixels at the reference resolution; 0 for none")
    opening_iterations: int = Field(1, ge=1)
    opening_shape: Literal["rect", "ellipse", "cross"] = "ellipse"

    @model_validator(mode="after")
    def _odd(self):
        _odd_or_zero(self.opening_size, "opening_size")
        return self


class MorphologySettings(_Strict):
    kernel_size: int = Field(5, ge=1, description="odd, pixels at the reference resolution")
    kernel_shape: Literal["rect", "ellipse", "cross"] = "rect"
    iterations: int = Field(1, ge=1)
    min_pixels: int = Field(200, ge=0, description="dynamic pixels a component needs, at the reference resolution")
    fill_holes: bool = False
    min_bbox_area: int = Field(0, ge=0, description="pixels^2 at the reference resolution")

    @model_validator(mode="after")
    def _odd(self):
        if self.kernel_size % 2 == 0:
            raise ValueError(f"`kernel_size` must be odd, got {self.kernel_size}")
        return self


class InstanceSettings(_Strict):
    min_area: int = Field(20, ge=0, description="pixels at the reference resolution")
    connectivity: Literal[4, 8] = 8


class Scaling(_Strict):
    """Pixel sizes are given at this resolution and scaled by sqrt(frame area / reference area)."""

    enabled: bool = True
    reference_width: int = Field(640, ge=1)
    reference_height: int = Field(480, ge=1)

    def factor(self, height: int, width: int) -> float:
        if not self.enabled:
            return 1.0
        return math.sqrt((height * width) / (self.reference_height * self.reference_width))


class MethodSettings(_Strict):
    """Every setting of the labelling method, one section per step."""

    ofs: OFSSettings = OFSSettings()
    tfs: TFSSettings = TFSSettings()
    difference: DifferenceSettings = DifferenceSettings()
    threshold: ThresholdSettings = ThresholdSettings()
    voting: VotingSettings = VotingSettings()
    shadows: ShadowSettings = ShadowSettings()
    superpixels: SuperpixelSettings = SuperpixelSettings()
    morphology: MorphologySettings = MorphologySettings()
    instances: InstanceSettings = InstanceSettings()
    scaling: Scaling = Scaling()


METHOD_SECTIONS = tuple(MethodSettings.model_fields)


def _odd_at_least(x: float, low: int = 1) -> int:
    n = max(low, int(round(x)))
    return n if n % 2 else n + 1


def _scaled_odd(size: int, f: float) -> int:
    return 0 if size == 0 else _odd_at_least(size * f)


def superpixel_kwargs(s: SuperpixelSettings, scaling: Scaling, height: int, width: int) -> tuple[dict, dict]:
    """Keyword arguments of :func:`stages.superpixels.slic_superpixels` and :func:`superpixel_mask`."""
    f = scaling.factor(height, width)
    slic_kw = dict(n_segments=s.n_segments, compactness=s.compactness, sigma=s.sigma * f, max_num_iter=s.max_num_iter,
                   scale=min(s.scale, 1.0 if s.max_side is None else s.max_side / max(height, width)),
                   margin=s.region_margin)
    mask_kw = dict(
        min_fraction=s.min_fraction,
        fill_holes=s.fill_holes,
        fill_holes_before=s.fill_holes_before,
        opening_size=_scaled_odd(s.opening_size, f),
        opening_iterations=s.opening_iterations,
        opening_shape=s.opening_shape,
    )
    return slic_kw, mask_kw


def shadow_kwargs(s: ShadowSettings, scaling: Scaling, height: int, width: int) -> dict:
    """Keyword arguments of :func:`stages.shadows.shadow_mask` (the window scales with the frame)."""
    f = scaling.factor(height, width)
    return dict(min_ratio=s.min_ratio, max_ratio=s.max_ratio, max_chroma=s.max_chroma,
                min_correlation=s.min_correlation, window=_odd_at_least(s.window * f, 3))


def morphology_kwargs(s: MorphologySettings, scaling: Scaling, height: int, width: int) -> dict:
    """Keyword arguments of :func:`stages.morphology.morphological_filter`."""
    f = scaling.factor(height, width)
    return dict(
        kernel_size=_odd_at_least(s.kernel_size * f),
        min_pixels=int(round(s.min_pixels * f * f)),
        kernel_shape=s.kernel_shape,
        iterations=s.iterations,
        fill_holes=s.fill_holes,
        min_bbox_area=int(round(s.min_bbox_area * f * f)),
    )


def instance_kwargs(s: InstanceSettings, scaling: Scaling, height: int, width: int) -> dict:
    """Keyword arguments of :func:`stages.instances.label_instances`."""
    f = scaling.factor(height, width)
    return dict(min_area=int(round(s.min_area * f * f)), connectivity=s.connectivity)
