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
    # measured: paper F1 0.53 (precision 0.41), default 0.77 (precision 0.67, recall 0.90)
    f1 = {}
    for preset in ("paper", "default"):
        path = write_workflow(tmp_path / preset, {"preset": preset, "output": "run", "ofs": {"every": 2},
                                                  "clips": [{"path": str(shaky_clip)}]})
        summary = run_workflow(load_workflow(path))
        f1[preset] = summary.metrics["f1"]
    assert f1["default"] > f1["paper"] + 0.1, f1
