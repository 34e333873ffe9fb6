"""The `label` command: errors a user can cause, and the exports."""

import json

import pytest
from typer.testing import CliRunner

from pipeline.cli import app

from .conftest import write_workflow

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.mark.parametrize(
    "data, expected",
    [
        ({"clips": [{"path": "x"}], "voting": {"tau": 0.5}}, "voting.tau: unknown key; did you mean `tau_c`?"),
        ({"clips": [{"path": "x"}], "voting": {"tau_c": 1.5}}, "voting.tau_c: Input should be less than or equal to 1 (got 1.5)"),
        ({"clips": [{"path": "x"}], "threshold": {"k": -1}}, "threshold.k: Input should be greater than or equal to 0"),
        ({"clips": [{"path": "x"}], "morphology": {"kernel_size": 4}}, "morphology: `kernel_size` must be odd"),
        ({"clips": [{"path": "x"}], "superpixels": {"n_segments": "many"}}, "superpixels.n_segments: Input should be a valid integer"),
        ({"clips": [{"path": "x"}], "preset": "papr"}, "preset: unknown preset 'papr'; did you mean `paper`?"),
        ({"clips": [{"path": "x"}], "tfs": {"methd": "even"}}, "tfs.methd: unknown key; did you mean `method`?"),
        ({"clips": []}, "clips: List should have at least 1 item"),
        ({"clip": [{"path": "x"}]}, "clip: unknown key; did you mean `clips`?"),
        ({"clips": [{"path": "missing/*.mp4"}]}, "clips.0.path: glob matches no video or folder"),
        ({"clips": [{"path": "missing.mp4"}]}, "clips.0.path: no such file or folder"),
    ],
)
def test_bad_workflow_is_one_line_naming_file_and_field(tmp_path, data, expected):
    path = write_workflow(tmp_path, {"output": "out", **data})
    result = run("run", path)
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert any(expected in line and str(path) in line for line in lines), result.stderr
    assert "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


def test_missing_or_broken_workflow_file(tmp_path):
    result = run("run", tmp_path / "nope.yaml")
    assert result.exit_code == 2 and "nope.yaml: no such workflow file" in result.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("clips: [\n")
    result = run("run", bad)
    assert result.exit_code == 2 and "bad.yaml: line" in result.stderr and "not valid YAML" in result.stderr


def test_unsafe_yaml_is_refused(tmp_path):
    bad = tmp_path / "evil.yaml"
    bad.write_text("clips: !!python/object/apply:os.system ['echo hacked']\n")
    result = run("run", bad)
    assert result.exit_code == 2 and "not valid YAML" in result.stderr


def test_run_and_export_again(demo_run, tmp_path):
    _, summary = demo_run
    out = tmp_path / "elsewhere" / "instances.json"
    result = run("export", "coco", summary.run_dir, "-o", out)
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    first = data["images"][0]["file_name"]
    assert (out.parent / first).resolve().is_file()
    again = json.loads((summary.run_dir / "instances.json").read_text())
    assert [a["segmentation"] for a in again["annotations"]] == [a["segmentation"] for a in data["annotations"]]
    result = run("export", "masks", summary.run_dir, "-o", tmp_path / "masks")
    assert result.exit_code == 0 and "wrote 15 masks" in result.stdout
    assert len(list((tmp_path / "masks").rglob("*.png"))) == 15


def test_export_refuses_to_overwrite_a_foreign_file(demo_run, tmp_path):
    _, summary = demo_run
    target = tmp_path / "mine.json"
    target.write_text('{"something": "else"}')
    result = run("export", "coco", summary.run_dir, "-o", target)
    assert result.exit_code == 2 and "not written by dynlabel" in result.stderr
    assert target.read_text() == '{"something": "else"}'
    assert run("export", "coco", summary.run_dir, "-o", target, "--overwrite").exit_code == 0


def test_export_of_a_folder_that_is_no_run(tmp_path):
    result = run("export", "coco", tmp_path)
    assert result.exit_code == 2 and "not a run directory" in result.stderr


def test_cli_demo_run_prints_summary_and_quality(tmp_path):
    from .conftest import demo_workflow_data

    data = demo_workflow_data()
    data["demo"].update(clips=1, frames=30)
    data["ofs"] = {"every": 2}
    path = write_workflow(tmp_path, data)
    result = run("run", path, "--no-progress")
    assert result.exit_code == 0, result.output
    assert "street-01" in result.stdout and "precision" in result.stdout
    result = run("run", path, "--no-progress")
    assert result.exit_code == 0 and "reused" in result.stdout
