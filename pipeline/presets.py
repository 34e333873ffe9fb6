"""Named sets of method settings; a workflow picks one with ``preset:`` and overrides any value.

``paper``
    Zhou et al., Section III-B, exactly; where the paper gives no value the
    choice is documented in :mod:`pipeline.settings` (SLIC 400 segments,
    compactness 10, sigma 1; components need 200 dynamic pixels at 640x480;
    instances 20 pixels; every 6th frame in the OFS; TFS evenly spaced).
``default``
    The best measured variant (``benchmarks/quality.py``): colour differences, a
    per-pixel threshold from the noise level of the OFS instead of one per ADF (5 x a
    sigma-clipped MAD, so that busy lanes keep the noise level of the empty road; between
    12 and 48 levels, so that a lane that queued cars cover in most frames is not blind), no
    superpixel growth (it spreads masks onto shadows and road), shadow suppression
    against the OFS median, the paper's 5 x 5 closing with holes filled, and frames
    registered against camera shake.
``authors``
    The values of the authors' published code (``zgxsin/semester-project``,
    ``samples/mask_extraction/mask_extraction.py``), see ``../shared/paper/NOTES.md``.
    Two differences remain: their code keeps a component by its dilated size, this
    one by its count of dynamic pixels, and their superpixel rule is ``>= 5 %``
    where this one is ``> 5 %``.
"""

from __future__ import annotations

PRESETS: dict[str, dict] = {
    "default": {
        "ofs": {"stabilize": True},
        "difference": {"intensity": "colour"},
        "threshold": {"method": "noise", "noise_k": 5.0, "min_level": 12.0, "max_level": 48.0, "noise_clip": 3.0},
        "shadows": {"enabled": True},
        "superpixels": {"enabled": False},
        "morphology": {"kernel_size": 5, "fill_holes": True, "min_pixels": 160},
    },
    "paper": {},
    "authors": {
        "ofs": {"every": 30},
        "tfs": {"method": "stride", "start": 2, "step": 10, "margin": 2},
        "threshold": {"k": 2.0},
        "voting": {"tau_c": 0.6557},
        "superpixels": {
            "n_segments": 1000,
            "sigma": 5.0,
            "compactness": 25.0,
            "fill_holes": False,
            "fill_holes_before": True,
            "opening_size": 3,
            "opening_iterations": 2,
            "opening_shape": "ellipse",
        },
        "morphology": {
            "kernel_size": 7,
            "kernel_shape": "ellipse",
            "iterations": 5,
            "fill_holes": True,
            "min_pixels": 3000,
            "min_bbox_area": 4000,
        },
        "instances": {"min_area": 20},
    },
}
