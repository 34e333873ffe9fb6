"""The `default` preset against the paper's on footage with shadows and camera shake."""

import pytest

from pipeline.demo import generate_clip
from pipeline.presets import PRESETS
from pipeline.run import run_workflow
from pipeline.workflow import load_workflow, parse_workflow

from .conftest import write_workflow


def test_every_preset_is_a_valid_workflow():
    for name in PRESETS:
        wf = parse_workflow({"preset": name, "clips": [{"path": "x"}]})
        assert wf.preset == name
    assert parse_workflow({"clips": [{"path": "x"}]}).preset == "default"
    assert parse_workflow({"preset": "paper", "clips": [{"path": "x"}]}).method.threshold.k == 1.0
    assert parse_workflow({"preset": "authors", "clips": [{"path": "x"}]}).method.voting.tau_c == 0.6557


@pytest.fixture(scope="module")
def shaky_clip(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shaky") / "street"
    generate_clip(folder, frames=60, width=240, height=180, seed=4, shadows=True, shake=1.5)
    return folder


def test_default_beats_paper_with_shadows_and_camera_shake(shaky_clip, tmp_path):
    # measured: paper F1 0.53 (precision 0.41), default 0.84 (precision 0.74, recall 0.98)
    f1 = {}
    for preset in ("paper", "default"):
        path = write_workflow(tmp_path / preset, {"preset": preset, "output": "run", "ofs": {"every": 2},
                                                  "clips": [{"path": str(shaky_clip)}]})
        summary = run_workflow(load_workflow(path))
        f1[preset] = summary.metrics["f1"]
    assert f1["default"] > f1["paper"] + 0.1, f1


def test_registered_masks_lie_on_the_frames_as_shot(tmp_path):
    """With a shaking camera the frames are registered for the differences, but the stored frames,
    the exported images and the masks stay in each source frame's own coordinates."""
    import cv2
    import numpy as np
    import zarr

    folder = tmp_path / "shaky"
    generate_clip(folder, frames=60, width=240, height=180, seed=11, shake=1.0)
    f1 = {}
    for stabilize in (True, False):
        path = write_workflow(tmp_path / f"s{stabilize}", {"output": "run", "ofs": {"every": 2, "stabilize": stabilize},
                                                           "clips": [{"path": str(folder)}]})
        summary = run_workflow(load_workflow(path))
        f1[stabilize] = summary.metrics["f1"]
        if stabilize:
            group = zarr.open_group(summary.run_dir / "store.zarr" / "clips" / "shaky", mode="r")
            assert any(m is not None for m in group.attrs["ofs_motion"])  # the shake was found
            name = group.attrs["ofs_names"][5]
            source = cv2.cvtColor(cv2.imread(str(folder / "input" / f"{name}.png")), cv2.COLOR_BGR2RGB)
            np.testing.assert_array_equal(group["ofs"][5], source)
    # measured: registered 0.97, not registered 0.95; before masks were moved back onto the
    # frames as shot, registration scored 0.89 (every mask off by the frame's shake)
    assert f1[True] > 0.93 and f1[True] > f1[False], f1


def test_frames_that_cannot_be_registered_are_counted_and_reported(tmp_path):
    from typer.testing import CliRunner

    from pipeline.cli import app

    folder = tmp_path / "jumpy"
    generate_clip(folder, frames=40, width=240, height=180, seed=5, shake=25.0)  # jumps far past 5 % of 240
    path = write_workflow(tmp_path / "w", {"output": "run", "ofs": {"every": 2}, "clips": [{"path": str(folder)}]})
    summary = run_workflow(load_workflow(path))
    clip = summary.clips[0]
    assert 0 < clip.unregistered < clip.n_ofs
    import zarr

    attrs = zarr.open_group(summary.run_dir / "store.zarr" / "clips" / "jumpy", mode="r").attrs
    assert len(attrs["ofs_unregistered"]) == clip.unregistered
    assert all(attrs["ofs_motion"][i] is None for i in attrs["ofs_unregistered"])  # left as shot
    wide = write_workflow(tmp_path / "wide", {"output": "run", "ofs": {"every": 2, "max_shift": 0.5},
                                              "clips": [{"path": str(folder)}]})
    assert run_workflow(load_workflow(wide)).clips[0].unregistered < clip.unregistered
    result = CliRunner().invoke(app, ["run", str(path), "--no-report"])
    assert result.exit_code == 0 and "could not be registered" in result.output
