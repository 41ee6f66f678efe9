"""The force adversary: its action in [-1, 1] per declared axis, scaled and written to ``xfrc_applied``.

``xfrc_applied[body] = [fx, fy, fz, tx, ty, tz]`` is a wrench in the world frame applied at the body's
centre of mass; MuJoCo keeps it until it is overwritten, so every control step writes every declared
entry (zeros when there is no adversary action) and reset clears the whole array.
"""

from __future__ import annotations

import numpy as np

try:  # the ufunc itself: np.clip's Python wrapper alone costs a tenth of a control step
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover - older numpy
    _clip = np.clip

from qarl_bench.api import AdversaryDecl
from qarl_bench.errors import did_you_mean

AXES = ("x", "y", "z", "tx", "ty", "tz")  # column of xfrc_applied, in MuJoCo's order


def adversary_problems(
    decl: AdversaryDecl, body_names: list[str]
) -> list[tuple[tuple[str | int, ...], str]]:
    """Unknown bodies (in ``bodies`` or a per-body ``bound``), as (path, message) pairs."""
    problems: list[tuple[tuple[str | int, ...], str]] = []
    valid = ", ".join(body_names)
    for body in decl.bodies:
        if body not in body_names:
            problems.append(
                (
                    ("adversary", "bodies", body),
                    f"unknown body {body!r}{did_you_mean(body, body_names)}; valid bodies: {valid}",
                )
            )
    if isinstance(decl.bound, dict):
        for body in decl.bound:
            if body not in decl.bodies:
                problems.append(
                    (
                        ("adversary", "bound", body),
                        f"bound for {body!r}, which the adversary does not push"
                        f"{did_you_mean(body, decl.bodies)}; pushed bodies: "
                        + ", ".join(decl.bodies),
                    )
                )
        for body in decl.bodies:
            if body not in decl.bound:
                problems.append(
                    (("adversary", "bound"), f"no bound for pushed body {body!r}")
                )
    for body, axes in decl.bodies.items():
        if len(set(axes)) != len(axes):
            problems.append((("adversary", "bodies", body), f"repeated axis in {list(axes)}"))
        if not axes:
            problems.append((("adversary", "bodies", body), "no axes given"))
    return problems


class AdversaryForces:
    """Precomputed flat indices into ``xfrc_applied`` and the bound of each adversary dimension."""

    def __init__(self, decl: AdversaryDecl, body_names: list[str]):
        """``body_names[i]`` is the name of body id ``i`` (id 0 is the world)."""
        flat, scale, labels = [], [], []
        for body, axes in decl.bodies.items():
            body_id = body_names.index(body)
            for axis in axes:
                flat.append(6 * body_id + AXES.index(axis))
                scale.append(decl.bound_of(body))
                labels.append(f"{body}:{axis}")
        self.flat_index = np.asarray(flat, dtype=np.intp)
        self.scale = np.asarray(scale, dtype=np.float64)
        self.axes = tuple(labels)

    @property
    def dim(self) -> int:
        return len(self.axes)

    def write(self, xfrc_flat: np.ndarray, action: np.ndarray | None) -> None:
        """One vectorised assignment into the flat (nbody * 6,) view of xfrc_applied."""
        if action is None:
            xfrc_flat[self.flat_index] = 0.0
        else:
            xfrc_flat[self.flat_index] = _clip(action, -1.0, 1.0) * self.scale
