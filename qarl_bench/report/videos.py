"""The report's videos (``report: {videos: true}``): each finished trial's final protagonist, filmed.

``film`` runs ``qarl-bench render`` (``qarl_bench.run.render``) for every run folder, in its own
process with an offscreen OpenGL backend (``MUJOCO_GL=egl`` unless one is chosen), into
``videos/`` beside index.html (``videos/<run>/`` when several runs are combined): nominal and against
the trial's own adversary, one episode each, GIF. Without a GL backend that run's videos are skipped
with one line and the rest of the report is written. Frames depend only on the checkpoint and the
episode seed, and a trial id names its checkpoint, so videos already there for the same trials are
kept, not filmed again. ``html`` and ``markdown`` show them, each with its caption.
"""

from __future__ import annotations

import html as _html
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from qarl_bench.errors import UserError

KINDS = ("nominal", "adversary")
ANCHOR = "videos"


def _folder(out: Path, name: str, several: bool) -> Path:
    return out / "videos" / name if several else out / "videos"


def _kept(folder: Path, done: set[str]) -> list[dict[str, Any]] | None:
    """The videos already in ``folder`` when they cover every trial to film (None: film again)."""
    try:
        videos = json.loads((folder / "videos.json").read_text())
    except (OSError, ValueError):
        return None
    filmed = {v["trial_id"] for v in videos if (folder / v["file"]).exists()}
    return [v for v in videos if v["trial_id"] in done] if done <= filmed else None


def film(runs: list[tuple[str, Path, set[str]]], out: Path,
         log: Callable[[str], None]) -> list[dict[str, Any]]:
    """Videos of every run, as ``videos.json`` lists them, with ``file`` relative to ``out``.

    ``runs``: (name, run folder, the ids of the finished trials the report takes from it)."""
    from qarl_bench.run.render import render_in_subprocess

    videos: list[dict[str, Any]] = []
    for name, run, done in runs:
        folder = _folder(out, name, len(runs) > 1)
        if not done:
            continue
        found = _kept(folder, done)
        if found is None:
            try:
                found = render_in_subprocess(run, folder, kinds=KINDS)
            except UserError as exc:
                log(f"qarl-bench: videos of {run} skipped: {exc}")
                continue
        prefix = folder.relative_to(out).as_posix()
        # a trial finished in two runs is shown once, from the run the report reads it from
        videos += [{**v, "file": f"{prefix}/{v['file']}"} for v in found if v["trial_id"] in done]
    return videos


def html(videos: list[dict[str, Any]]) -> list[str]:
    """A section of the HTML page: every video with its caption, side by side."""
    if not videos:
        return []
    e = _html.escape
    parts = [f'<section id="{ANCHOR}"><h2>Videos</h2>',
             "<p>The final protagonist of each trial, nominal and against its own adversary (arrows: "
             "the adversary's forces), one evaluation episode; the return is written on every frame."
             "</p>", '<div style="display: flex; flex-wrap: wrap; gap: 1em;">']
    for v in videos:
        parts.append(f'<figure class="video" style="margin: 0; width: 320px;">'
                     f'<img src="{e(v["file"])}" alt="{e(v["caption"])}" width="320">'
                     f"<figcaption>{e(v['caption'])}</figcaption></figure>")
    return parts + ["</div>", "</section>"]


def markdown(videos: list[dict[str, Any]]) -> list[str]:
    if not videos:
        return []
    lines = ["## Videos", "", "The final protagonist of each trial, nominal and against its own adversary "
             "(arrows: the adversary's forces), one evaluation episode.", ""]
    for v in videos:
        lines += [f"![{v['caption']}]({v['file']})", "", f"*{v['caption']}*", ""]
    return lines
