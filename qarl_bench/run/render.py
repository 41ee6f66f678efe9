"""Videos of trained protagonists: nominal, against their own adversary, against a best response.

``film(run_dir, ...)`` rebuilds each finished trial group from its final checkpoint and plays one
evaluation episode per kind (the same episode seeds as the evaluation's first point), drawing the
frames of the chosen seed offscreen with MuJoCo's renderer. The adversary's forces are drawn as arrows
(MuJoCo's perturbation-force flag shows ``xfrc_applied``; arrows are scaled so the declared bound is
about a third of the model's extent) and the running return is written on each frame. Frames depend only
on the checkpoint and the episode seed: the same run gives the same pixels.

Rendering needs an OpenGL backend chosen before MuJoCo is imported: ``MUJOCO_GL=egl`` (offscreen,
software EGL works) or ``glfw`` / ``osmesa``. ``render_in_subprocess`` runs ``film`` in a fresh process
with ``MUJOCO_GL=egl`` unless the caller chose a backend, so a missing GL library fails that process
with one clear line and never the caller. Videos are GIF (Pillow, always there) or MP4 (needs
``pip install 'qarl-bench[video]'``: imageio with its ffmpeg plugin).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from qarl_bench.errors import UserError
from qarl_bench.store import RunFolder

if TYPE_CHECKING:
    from qarl_bench.registry import Registry

KINDS = ("nominal", "adversary", "best_response")
_NO_GL = ("", "disable", "disabled", "off", "false", "0")


@dataclass(frozen=True)
class Video:
    trial_id: str
    environment: str
    algorithm: str
    seed: int
    kind: str
    file: str  # relative to the output folder
    episode_return: float
    frames: int

    @property
    def caption(self) -> str:
        return (f"{self.environment} · {self.algorithm} · seed {self.seed} · {self.kind.replace('_', ' ')}"
                f": return {self.episode_return:.1f} over {self.frames} frames")


def _groups(run_dir: Path, wanted: Sequence[str] | None) -> list[tuple[list[Any], set[str]]]:
    """Finished trial groups (members in training order) and which of their trials to film."""
    run = RunFolder(run_dir)
    store = run.open_store(readonly=True)
    try:
        rows = store.trial_records(status="done")
    finally:
        store.close()
    known = set(rows)
    for tid in wanted or ():
        if tid not in known:
            raise UserError(f"{run_dir}: no finished trial {tid!r}")
    from qarl_bench.suite.plan import Trial

    by_group: dict[str, list[Any]] = {}
    for r in rows.values():
        group = run.group_of(r.id)
        if group is None:
            continue
        trial = replace(Trial.from_json(r.config), device="cpu")  # filmed on the CPU
        by_group.setdefault(group, []).append(trial)
    out = []
    for gid, members in sorted(by_group.items()):
        members.sort(key=lambda t: t.seed)  # the plan expands seeds in ascending order
        film_ids = {t.id for t in members if not wanted or t.id in wanted}
        if film_ids and run.checkpoint(gid).exists():
            out.append((members, film_ids))
    return out


def _renderer(env, height: int, width: int):
    import mujoco

    if not hasattr(mujoco, "Renderer"):
        raise UserError("rendering needs an OpenGL backend: set MUJOCO_GL=egl (offscreen) or glfw")
    try:
        renderer = mujoco.Renderer(env.model, height, width)
    except Exception as exc:  # the GL library is missing or refuses a context
        raise UserError(f"cannot open an OpenGL context (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}): "
                        f"{type(exc).__name__}: {exc}") from exc
    option = mujoco.MjvOption()
    option.flags[mujoco.mjtVisFlag.mjVIS_PERTFORCE] = True
    forces = getattr(env, "forces", None)
    bound = float(np.max(np.abs(forces.scale))) if forces is not None and hasattr(forces, "scale") else 1.0
    env.model.vis.map.force = 0.33 * env.model.stat.extent / max(bound, 1e-9)
    camera = 0 if env.model.ncam > 0 else -1
    return renderer, option, camera


def _caption(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    draw.rectangle((0, 0, image.width, 14), fill=(0, 0, 0))
    draw.text((3, 1), text, fill=(255, 255, 255))
    return np.asarray(image)


def _episode(envs, index: int, protagonist, adversary, seed: int, deterministic: bool, render,
             every: int, max_frames: int | None, label: str) -> tuple[list[np.ndarray], float]:
    """One lockstep episode in all K environments; frames of environment ``index``."""
    k = len(envs)
    obs = np.stack([env.reset(seed) for env in envs])
    alive = np.ones(k, dtype=bool)
    total = np.zeros(k)
    frames: list[np.ndarray] = []
    step = 0
    while alive.any():
        action = protagonist.act(obs, deterministic)
        adv = adversary.act(obs, deterministic) if adversary is not None else None
        for i in np.flatnonzero(alive):
            if i == index and alive[index] and step % every == 0 and (max_frames is None
                                                                      or len(frames) < max_frames):
                if getattr(envs[i], "forces", None) is not None:  # force kind: arrows of this step
                    envs[i]._apply_adversary(action[i], None if adv is None else adv[i])
                frames.append(_caption(render(envs[i]), f"{label}  t={step}  return {total[i]:.1f}"))
            o, r, terminated, truncated = envs[i].step(action[i], None if adv is None else adv[i])
            obs[i] = o
            total[i] += r
            if terminated or truncated:
                alive[i] = False
        step += 1
    return frames, float(total[index])


def _write(path: Path, frames: list[np.ndarray], fps: int) -> Path:
    if path.suffix == ".mp4":
        try:
            import imageio.v3 as iio
        except ImportError as exc:
            raise UserError("MP4 videos need imageio and its ffmpeg plugin: "
                            "pip install 'qarl-bench[video]' (or use --format gif)") from exc
        iio.imwrite(path, np.stack(frames), fps=fps, codec="libx264", macro_block_size=1)
        return path
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0,
                   optimize=False)
    return path


def film(run_dir: Path, out: Path, trial_ids: Sequence[str] | None = None, episodes: int = 1,
         kinds: Sequence[str] = ("nominal", "adversary"), width: int = 320, height: int = 240,
         every: int = 2, max_frames: int | None = None, fmt: str = "gif", *,
         registry: Registry) -> list[Video]:
    """Film every finished trial of a run folder (or those named); writes ``out/*.{gif,mp4}`` and
    ``out/videos.json``. ``every``: keep one frame in so many control steps. ``registry``: where the
    trials' environments and algorithms come from."""
    import mujoco

    from qarl_bench.run.evaluation import episode_seeds
    from qarl_bench.run.worker import _load, build_agent

    run_dir, out = Path(run_dir), Path(out)
    bad = sorted(set(kinds) - set(KINDS))
    if bad:
        raise UserError(f"unknown video kind {bad[0]!r}; known: {', '.join(KINDS)}")
    groups = _groups(run_dir, trial_ids)
    if not groups:
        raise UserError(f"{run_dir}: no finished trial with a checkpoint to film")
    out.mkdir(parents=True, exist_ok=True)
    videos: list[Video] = []
    for members, film_ids in groups:
        agent, make_env, _ = build_agent(members, registry=registry)
        agent.load_state_dict(_load(RunFolder(run_dir).checkpoint(_group_id(members)))["agent"])
        cfg = members[0].evaluation
        envs = [make_env() for _ in members]
        try:
            renderer, option, camera = _renderer(envs[0], height, width)

            def render(env, renderer=renderer, option=option, camera=camera):
                mujoco.mj_forward(env.model, env.data)
                renderer.update_scene(env.data, camera=camera, scene_option=option)
                return renderer.render().copy()

            opponents = {"nominal": None, "adversary": agent.adversary()}
            for index, trial in enumerate(members):
                if trial.id not in film_ids:
                    continue
                for kind in kinds:
                    if kind == "adversary" and opponents["adversary"] is None:
                        continue  # SAC, CAT, MixedNE-LD: no trained adversary to film against
                    opponent = opponents.get(kind)
                    if kind == "best_response":
                        from qarl_bench.run.best_response import train_best_response

                        if cfg.best_response is None:
                            continue
                        opponent = train_best_response(agent, make_env, cfg.best_response,
                                                       seeds=[t.seed for t in members],
                                                       deterministic=cfg.deterministic, device="cpu")
                    seeds = episode_seeds(cfg, kind if kind != "best_response" else "best_response", 0,
                                          episodes)
                    for e, seed in enumerate(seeds):
                        label = f"{trial.env_id} {trial.algorithm_label} s{trial.seed} {kind}"
                        frames, ret = _episode(envs, index, agent.protagonist(), opponent, int(seed),
                                               cfg.deterministic, render, every, max_frames, label)
                        name = f"{trial.id}-{kind}-{e}.{fmt}"
                        _write(out / name, frames, fps=max(1, 50 // every))
                        videos.append(Video(trial.id, trial.env_id, trial.algorithm_label, trial.seed,
                                            kind, name, ret, len(frames)))
            renderer.close()
        finally:
            for env in envs:
                env.close()
    (out / "videos.json").write_text(json.dumps([{**asdict(v), "caption": v.caption} for v in videos],
                                                indent=2))
    return videos


def _group_id(members: list[Any]) -> str:
    from qarl_bench.run.worker import group_id

    return group_id(members)


def render_in_subprocess(run_dir: Path, out: Path, trial_ids: Sequence[str] = (), episodes: int = 1,
                         kinds: Sequence[str] = ("nominal", "adversary"), fmt: str = "gif",
                         max_frames: int | None = None) -> list[dict[str, Any]]:
    """``film`` in a fresh process with an offscreen GL backend; a failure is one UserError line."""
    env = dict(os.environ)
    if env.get("MUJOCO_GL", "").lower() in _NO_GL:
        env["MUJOCO_GL"] = "egl"
    cmd = [sys.executable, "-m", "qarl_bench.run.render", str(run_dir), "--out", str(out),
           "--episodes", str(episodes), "--format", fmt, "--kinds", ",".join(kinds)]
    for tid in trial_ids:
        cmd += ["--trial", tid]
    if max_frames is not None:
        cmd += ["--max-frames", str(max_frames)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        raise UserError(lines[-1].removeprefix("qarl-bench: ") if lines else
                        f"rendering failed (exit {proc.returncode})")
    return json.loads((Path(out) / "videos.json").read_text())


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m qarl_bench.run.render")
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--trial", action="append", default=[])
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--format", choices=("gif", "mp4"), default="gif")
    parser.add_argument("--kinds", default="nominal,adversary")
    parser.add_argument("--max-frames", type=int, default=None)
    args = parser.parse_args(argv)
    from qarl_bench.registry import build_registry

    try:
        film(args.run_dir, args.out, args.trial or None, args.episodes, args.kinds.split(","),
             max_frames=args.max_frames, fmt=args.format, registry=build_registry())
    except UserError as exc:
        print(f"qarl-bench: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
