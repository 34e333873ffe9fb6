from pathlib import Path

import pytest
import yaml

from pipeline.run import run_workflow
from pipeline.workflow import load_workflow

ROOT = Path(__file__).resolve().parents[2]


def write_workflow(folder: Path, data: dict, name: str = "w.yaml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def demo_workflow_data(demo_dir: str = "data/demo") -> dict:
    """workflows/demo.yaml with its paths moved into a test's folder."""
    data = yaml.safe_load((ROOT / "workflows" / "demo.yaml").read_text())
    data["demo"]["directory"] = demo_dir
    data["clips"] = [{"path": f"{demo_dir}/street-*"}]
    data["output"] = "run"
    return data


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """The demo workflow, run once with the threaded scheduler."""
    folder = tmp_path_factory.mktemp("demo")
    path = write_workflow(folder, demo_workflow_data())
    workflow = load_workflow(path)
    summary = run_workflow(workflow)
    return workflow, summary
