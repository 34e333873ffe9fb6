"""The HTML report of the demo run: complete, every link resolves, and it renders in Chromium."""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from pipeline.report import STEPS, write_report


@pytest.fixture(scope="module")
def report(demo_run):
    _, summary = demo_run
    return summary, write_report(summary.run_dir)


def links(page: Path) -> list[str]:
    return re.findall(r"(?:src|href)='([^'#]+)'", page.read_text())


def test_report_lists_every_clip_and_query_frame(report):
    summary, index = report
    text = index.read_text()
    for clip in summary.clips:
        assert f"clips/{clip.name}.html" in text
        page = index.parent / "clips" / f"{clip.name}.html"
        body = page.read_text()
        import zarr

        group = zarr.open_group(summary.run_dir / "store.zarr", mode="r")["clips"][clip.name]
        for frame in group.attrs["query_names"]:
            assert f"id='{frame}'" in body
        for step in ("ADF against OFS frame", "BDF", "vote count", "voted mask", "superpixels",
                     "superpixel mask", "instances", "errors against ground truth"):
            assert step in body
    assert len(STEPS) == 8


def test_every_linked_file_exists(report):
    _, index = report
    pages = [index, *sorted((index.parent / "clips").glob("*.html"))]
    n = 0
    for page in pages:
        for link in links(page):
            assert (page.parent / link).resolve().is_file(), f"{page.name} links {link}"
            n += 1
    assert n > 100


def test_failed_clips_are_listed(tmp_path, demo_run):
    import json

    _, summary = demo_run
    run_dir = tmp_path / "run"
    shutil.copytree(summary.run_dir, run_dir, ignore=shutil.ignore_patterns("report", "images", "masks"))
    manifest = json.loads((run_dir / "manifest.json").read_text())
    manifest["clips"][1].update(status="failed", error="ingest: broken.mp4: cannot open the video")
    (run_dir / "manifest.json").write_text(json.dumps(manifest))
    text = write_report(run_dir).read_text()
    assert "Failed clips" in text and "broken.mp4: cannot open the video" in text


def ensure_chromium():
    if shutil.which("chromium") and shutil.which("chromedriver"):
        return
    if os.name != "posix" or os.geteuid() != 0 or not shutil.which("apt-get"):
        pytest.skip("headless Chromium is not installed and cannot be installed here (needs root and apt-get)")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    subprocess.run(["apt-get", "update", "-qq"], check=True, env=env, capture_output=True)
    subprocess.run(["apt-get", "install", "-y", "-qq", "chromium", "chromium-driver"], check=True, env=env,
                   capture_output=True)


def test_report_renders_in_headless_chromium(report, tmp_path):
    ensure_chromium()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    _, index = report
    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
                 f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1200,1400"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    try:
        for page in [index, *sorted((index.parent / "clips").glob("*.html"))]:
            driver.get(page.as_uri())
            driver.execute_script("document.querySelectorAll('img').forEach(i => i.loading = 'eager')")
            driver.execute_async_script(
                "const done = arguments[arguments.length - 1];"
                "Promise.all(Array.from(document.images).map(i => i.decode().catch(() => null))).then(done);"
            )
            broken = driver.execute_script(
                "return Array.from(document.images).filter(i => !i.complete || i.naturalWidth === 0).map(i => i.src)"
            )
            assert broken == [], f"{page.name}: {broken}"
            assert driver.execute_script("return document.images.length") > 0 or page == index
        driver.get(index.as_uri())
        shot = tmp_path / "index.png"
        driver.save_screenshot(str(shot))
    finally:
        driver.quit()
    import cv2

    img = cv2.imread(str(shot))
    assert img is not None and img.std() > 10  # not blank: text, tables and lines
    assert (img < 128).mean() > 0.005
