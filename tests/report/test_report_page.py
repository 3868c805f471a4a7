"""report.html as a browser gets it: every <img> decodes or exists, every local link
exists, and (where Debian's chromium is installed) the page renders in headless Chromium
through ``bench/report_screenshot.py``."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread
from recording.synthetic import write_synthetic_run

from uavmission.api.report import MAX_NAME, build_report

from .test_simulate_figures import _sim_topics

CHROMIUM = Path("/usr/bin/chromium")
SCRIPT = Path(__file__).resolve().parents[2] / "bench" / "report_screenshot.py"


def _script():
    spec = importlib.util.spec_from_file_location("report_screenshot", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory):
    base = tmp_path_factory.mktemp("page")
    runs = [write_synthetic_run(base / "a", steps=30, extra=_sim_topics).path.parent,
            write_synthetic_run(base / "b", planner="lawnmower", seed=2, steps=30).path.parent]
    return build_report(runs, base / "rep", fmt="pdf")  # PNGs inlined, PDFs linked


def test_every_image_and_link_of_the_page_is_there(report) -> None:
    shot = _script()
    problems, sizes = shot.check_page(report.html)
    assert problems == []
    assert len(sizes) == len(report.figures) and all(w > 300 and h > 200 for w, h in sizes)
    assert all(len(p.name) <= MAX_NAME for p in report.figures)
    # a page pointing at a missing file is caught
    broken = report.html.with_name("broken.html")
    broken.write_text(report.html.read_text().replace(report.figures[0].name, "gone.pdf"))
    problems, _ = shot.check_page(broken)
    assert problems and all("gone.pdf" in p for p in problems)
    broken.unlink()


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (Debian's package)")
def test_the_page_renders_in_headless_chromium(report, tmp_path: Path) -> None:
    shot = _script()
    out = shot.screenshot(report.html, tmp_path / "page.png", width=1400,
                          chromium=str(CHROMIUM))
    img = imread(out)
    assert img.shape[1] == 1400
    assert img.shape[0] > 1400 * len(report.figures) // 4  # the estimated full page height
    assert np.std(img[..., :3]) > 0.05  # not a blank page
    # the figures are drawn: the page is far from white over its first screens
    top = img[: 3000, :, :3]
    assert np.mean(top < 0.9) > 0.02
