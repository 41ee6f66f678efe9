"""report: {videos: true}: the report films the trained protagonists and shows them with captions."""

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest


def _egl_works() -> bool:
    probe = ("import mujoco; r = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8); "
             "r.render()")
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True).returncode == 0


needs_egl = pytest.mark.skipif(not _egl_works(), reason="no offscreen OpenGL (EGL) on this machine")


def cli(cwd: Path, *args: str, egl: bool = True) -> subprocess.CompletedProcess:
    """The command with MuJoCo's GL disabled, as the CLI's user has it; ``egl`` False also leaves EGL
    without a vendor library, so the renderer's process (which picks egl) finds no GL at all."""
    env = {**os.environ, "MUJOCO_GL": "disable"}
    if not egl:
        env["__EGL_VENDOR_LIBRARY_FILENAMES"] = os.devnull
    return subprocess.run([sys.executable, "-m", "qarl_bench.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("videos")
    (tmp / "s.yaml").write_text(textwrap.dedent("""
        name: s
        seeds: 1
        budget: {iterations: 1, episodes_per_phase: 1, horizon: 10}
        environments: [cartpole-swingup]
        algorithms: [rarl]
        evaluation: {episodes: 1, sweeps: false, grid: false}
        report: {videos: true, reference: rarl, bootstrap: 50, formats: [markdown, html]}
    """))
    proc = cli(tmp, "run", "s.yaml", "--plain", "--out", "run")
    assert proc.returncode == 0, proc.stderr
    return tmp / "run"


@needs_egl
def test_videos_are_filmed_and_shown_with_their_captions(run_dir, tmp_path):
    proc = cli(tmp_path, "report", str(run_dir), "--out", "rep")  # the command picks egl itself
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "rep"
    listed = json.loads((out / "videos" / "videos.json").read_text())
    assert [v["kind"] for v in listed] == ["nominal", "adversary"]
    page, md = (out / "index.html").read_text(), (out / "index.md").read_text()
    for v in listed:
        assert (out / "videos" / v["file"]).stat().st_size > 0
        src = f"videos/{v['file']}"
        assert re.search(rf'<img src="{re.escape(src)}" alt="[^"]+"', page)
        assert f"<figcaption>{v['caption']}</figcaption>" in page
        assert f"![{v['caption']}]({src})" in md and f"*{v['caption']}*" in md
    assert '<a href="#videos">Videos</a>' in page
    assert page.index('id="results"') < page.index('id="videos"') < page.index('id="robustness"')

    # The same trials, the same checkpoints: a rewrite keeps the videos (it needs no GL for that).
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "videos").iterdir()}
    again = cli(tmp_path, "report", str(run_dir), "--out", "rep", egl=False)
    assert again.returncode == 0 and "videos" not in again.stderr, again.stderr
    assert {p.name: p.stat().st_mtime_ns for p in (out / "videos").iterdir()} == stamps
    assert (out / "index.html").read_text() == page


def test_without_gl_the_videos_are_skipped_in_one_line(run_dir, tmp_path):
    proc = cli(tmp_path, "report", str(run_dir), "--out", "rep", egl=False)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "videos" in lines[0] and "skipped" in lines[0] and "GL" in lines[0], lines
    page = (tmp_path / "rep" / "index.html").read_text()
    assert 'id="results"' in page and 'id="videos"' not in page
