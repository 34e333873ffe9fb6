import json
from pathlib import Path

import pytest

from pipeline.run import run_workflow
from pipeline.workflow import load_workflow
from tests.pipeline.conftest import demo_workflow_data, write_workflow

pytest.importorskip("torch")
pytest.importorskip("torchvision")


@pytest.fixture(scope="session")
def demo_coco(tmp_path_factory) -> Path:
    """A COCO file made by the demo pipeline: one clip at 160x120, 5 query frames."""
    folder = tmp_path_factory.mktemp("train-demo")
    data = demo_workflow_data()
    data["demo"].update(clips=1, frames=40, width=160, height=120)
    data["ofs"] = {"every": 2}
    summary = run_workflow(load_workflow(write_workflow(folder, data)))
    path = summary.run_dir / "instances.json"
    assert json.loads(path.read_text())["annotations"]
    return path


def one_image_coco(source: Path, out: Path) -> Path:
    """The first image of ``source`` that has instances, alone, as a COCO file beside it."""
    data = json.loads(source.read_text())
    img = next(i for i in data["images"] if any(a["image_id"] == i["id"] for a in data["annotations"]))
    data["images"] = [img]
    data["annotations"] = [a for a in data["annotations"] if a["image_id"] == img["id"]]
    out.write_text(json.dumps(data))
    return out
