"""Videos of trained protagonists: real MuJoCo scenes rendered offscreen (EGL), stable pixels."""

import hashlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from qarl_bench.errors import UserError
from qarl_bench.run.render import render_in_subprocess


def _egl_works() -> bool:
    probe = ("import mujoco; r = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8); "
             "r.render()")
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True).returncode == 0


needs_egl = pytest.mark.skipif(not _egl_works(), reason="no offscreen OpenGL (EGL) on this machine")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("render")
    suite = tmp / "s.yaml"
    suite.write_text(textwrap.dedent("""
        name: s
        seeds: 1
        budget: {iterations: 1, episodes_per_phase: 1, horizon: 20}
        environments: [cartpole-swingup]
        algorithms: [rarl]
        evaluation: {episodes: 1, sweeps: false, grid: false}
    """))
    env = {**os.environ, "MUJOCO_GL": "disable"}
    proc = subprocess.run([sys.executable, "-m", "qarl_bench.cli", "run", str(suite), "--plain",
                           "--out", str(tmp / "run")], cwd=tmp, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return tmp / "run"


def _frames(path: Path) -> list[np.ndarray]:
    from PIL import Image, ImageSequence

    return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(Image.open(path))]


@needs_egl
def test_same_run_same_frames_and_the_adversary_arrow_shows(run_dir, tmp_path):
    a = render_in_subprocess(run_dir, tmp_path / "a", kinds=("nominal", "adversary"), max_frames=2)
    b = render_in_subprocess(run_dir, tmp_path / "b", kinds=("nominal", "adversary"), max_frames=2)
    assert [v["kind"] for v in a] == ["nominal", "adversary"]
    for va, vb in zip(a, b, strict=True):
        pa, pb = (p / v["file"] for p, v in ((tmp_path / "a", va), (tmp_path / "b", vb)))
        assert hashlib.sha256(pa.read_bytes()).digest() == hashlib.sha256(pb.read_bytes()).digest()
        assert len(_frames(pa)) == 2 and "return" in va["caption"]
    nominal, pushed = (_frames(tmp_path / "a" / v["file"]) for v in a)
    assert not np.array_equal(nominal[1], pushed[1])  # the adversary moved the pole
    index = json.loads((tmp_path / "a" / "videos.json").read_text())
    assert index == a


ARROW = textwrap.dedent("""
    import numpy as np, mujoco
    from qarl_bench import envs
    from qarl_bench.run.render import _renderer
    env = envs.load("cartpole-swingup", horizon=10)
    env.reset(0)
    renderer, option, camera = _renderer(env, 120, 160)
    def frame(push):
        env._apply_adversary(np.zeros(env.spec.protagonist_action_dim),
                             np.full(env.spec.adversary_action_dim, push))
        mujoco.mj_forward(env.model, env.data)
        renderer.update_scene(env.data, camera=camera, scene_option=option)
        return renderer.render().copy()
    off, on, off_again = frame(0.0), frame(1.0), frame(0.0)
    assert np.array_equal(off, off_again)
    print(int(np.any(off != on, axis=-1).sum()))
""")


@needs_egl
def test_a_force_is_drawn_as_an_arrow_at_the_same_state():
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run([sys.executable, "-c", ARROW], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout.split()[-1]) > 50  # pixels of the arrow at the pushed pole


def test_without_gl_one_clear_line(run_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")
    with pytest.raises(UserError) as err:
        render_in_subprocess(run_dir, tmp_path / "v", max_frames=1)
    assert "\n" not in str(err.value) and ("GL" in str(err.value) or "MUJOCO_GL" in str(err.value))


@needs_egl
def test_render_command_writes_videos(run_dir, tmp_path):
    env = {**os.environ, "MUJOCO_GL": "disable"}  # the command picks egl for its renderer itself
    proc = subprocess.run([sys.executable, "-m", "qarl_bench.cli", "render", str(run_dir), "--out",
                           str(tmp_path / "v"), "--kinds", "nominal"], env=env, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    assert "1 video(s) written" in proc.stdout and list((tmp_path / "v").glob("*-nominal-0.gif"))
