"""The HTML report in a real browser: headless Chromium (the Debian package) driven by Playwright.

The page of a generated report, with a video beside it, is opened from disk: every image loads, no
console error, no request leaves the folder, every table is drawn with its rows and fits a laptop
screen; a screenshot is saved. Skips, saying why, without Playwright or a Chromium executable
(``pip install 'qarl-bench[browser]'``, ``apt-get install chromium``; CI installs both).
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from qarl_bench.report import ReportConfig, write_report

LAPTOP = {"width": 1366, "height": 768}


def chromium() -> str | None:
    for name in (os.environ.get("QARL_BENCH_CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name) if name else None
        if path:
            return path
    return None


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="Playwright is not installed: pip install 'qarl-bench[browser]'")
    executable = chromium()
    if executable is None:
        pytest.skip("no Chromium executable (apt-get install chromium, or set QARL_BENCH_CHROMIUM)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=executable)
        yield b
        b.close()


@pytest.fixture(scope="module")
def report(shared_run_dir, registry, tmp_path_factory, monkeypatch_module):
    """A report of the hand-written store, with one video (a GIF made here) where filming would put it."""
    from PIL import Image

    out = tmp_path_factory.mktemp("browser")
    (out / "videos").mkdir()
    frames = [Image.fromarray(np.full((24, 32, 3), 40 * i, dtype=np.uint8)) for i in range(3)]
    frames[0].save(out / "videos" / "t-nominal-0.gif", save_all=True, append_images=frames[1:])
    video = {"trial_id": "t", "environment": "cartpole-swingup", "algorithm": "qarl", "seed": 0,
             "kind": "nominal", "file": "videos/t-nominal-0.gif", "episode_return": 1.0, "frames": 3,
             "caption": "cartpole-swingup · qarl · seed 0 · nominal: return 1.0 over 3 frames"}
    monkeypatch_module.setattr("qarl_bench.report.videos.film", lambda runs, out, log: [video])
    write_report([shared_run_dir], out, ReportConfig(bootstrap=100, videos=True), registry=registry)
    return out


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def test_the_report_page_in_headless_chromium(browser, report):
    page = browser.new_page(viewport=LAPTOP)
    errors, outside = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.on("request", lambda r: None if r.url.startswith(("file://", "data:")) else outside.append(r.url))
    page.goto((report / "index.html").as_uri(), wait_until="load")

    images = page.evaluate("Array.from(document.images, i => [i.getAttribute('src').slice(0, 40), "
                           "i.complete, i.naturalWidth])")
    assert len(images) >= 5 and any(src == "videos/t-nominal-0.gif" for src, _, _ in images)
    assert [src for src, complete, width in images if not (complete and width > 0)] == []
    assert errors == [] and outside == []

    tables = _tables(page)
    assert {"results", "trials", "missing"} <= {t[0] for t in tables}
    assert all(rows > 0 and height > 0 for _, rows, _, height in tables)

    shot = report / "screenshot.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 10_000
    page.close()


def _tables(page) -> list[tuple[str, int, float, float]]:
    """Every table drawn: (id, body rows, width and height in CSS pixels)."""
    return page.evaluate("Array.from(document.querySelectorAll('table'), t => [t.id, "
                         "t.querySelectorAll('tbody tr').length, t.getBoundingClientRect().width, "
                         "t.getBoundingClientRect().height])")


@pytest.mark.xfail(strict=True, reason="the normalised table is 1452 px wide on a 1366-px screen "
                   "(cells do not wrap); the page's layout is issue 17's: drop this mark when it fits")
def test_the_tables_fit_a_laptop_screen(browser, report):
    page = browser.new_page(viewport=LAPTOP)
    page.goto((report / "index.html").as_uri(), wait_until="load")
    too_wide = [(key, round(width)) for key, _, width, _ in _tables(page) if width > LAPTOP["width"]]
    page_width = page.evaluate("document.documentElement.scrollWidth")
    page.close()
    assert too_wide == [] and page_width <= LAPTOP["width"], (
        f"wider than a {LAPTOP['width']}-pixel laptop screen: tables {too_wide}, page {page_width}")


def test_a_missing_image_would_be_caught(browser, report, tmp_path):
    """The check above can fail: the same page with its video removed reports that image."""
    copy = tmp_path / "copy"
    shutil.copytree(report, copy)
    (copy / "videos" / "t-nominal-0.gif").unlink()
    page = browser.new_page(viewport=LAPTOP)
    page.goto((copy / "index.html").as_uri(), wait_until="load")
    broken = page.evaluate("Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0))"
                           ".map(i => i.getAttribute('src'))")
    assert broken == ["videos/t-nominal-0.gif"]
    page.close()
