"""The robustness parameters as a figure shows them: each one's unit and its nominal value.

Both come from the environment declaration stored with every trial. A nominal value in a ``scale``
sweep is 1, a noise's is sigma 0; an ``absolute`` mass, friction, gear, damping or gravity (its
magnitude) is read from the environment's own model, built once per environment (no episode is
played). Where neither can be known (a field or option parameter, bodies, geoms, actuators or joints
of different nominal values, an environment that cannot be built here) it is None and the figure
says so rather than guessing.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from qarl_bench.registry import Registry

UNITS = {"mass": "kg", "friction": "friction coefficient", "gear": "gear ratio",
         "damping": "damping coefficient", "gravity": "m/s^2", "observation_noise": "sigma",
         "action_noise": "sigma, action units"}
NOISES = ("observation_noise", "action_noise")  # nominally off: sigma 0


def _decl(config: dict[str, Any]):
    from qarl_bench.api import EnvironmentDecl

    try:
        return EnvironmentDecl.model_validate(config["environment"])
    except Exception:  # noqa: BLE001 - a config of another version, or none: nothing to read
        return None


@contextmanager
def built_model(decl: Any, registry: Registry) -> Iterator[Any]:
    """The MuJoCo model of a stored environment declaration (built by ``registry``'s component, never
    stepped; closed after), or None when it cannot be built here (a plugin missing) or has no model."""
    try:
        env = registry.get("environment", decl.component).build(decl, decl.horizon or 1)
    except Exception:  # noqa: BLE001 - not buildable here (a plugin missing): unknown, not wrong
        yield None
        return
    try:
        yield getattr(env, "model", None)
    finally:
        env.close()


def axis_label(config: dict[str, Any], parameter: str) -> str:
    """'pole_mass (kg)', 'friction (x nominal)', or the bare name when the unit is unknown."""
    decl = _decl(config)
    p = decl.robustness.get(parameter) if decl is not None else None
    if p is None:
        return parameter
    if p.mode == "scale":
        return f"{parameter} (x nominal)"
    unit = UNITS.get(p.kind)
    return f"{parameter} ({unit})" if unit else parameter


def _same(values: np.ndarray) -> float | None:
    values = np.asarray(values, dtype=float)
    if not values.size or not np.allclose(values, values[0], rtol=1e-9, atol=0):
        return None
    return float(values[0])


def _from_model(model: Any, p: Any) -> float | None:
    import mujoco

    if p.kind == "mass":
        names = [model.body(i).name for i in range(model.nbody)]
        targets = [*(p.bodies or ()), *([p.body] if p.body else [])]
        return _same(np.array([model.body_mass[names.index(b)] for b in targets]))
    if p.kind == "friction":
        if p.geoms is None:
            return _same(model.geom_friction[:, 0])
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in p.geoms]
        return _same(model.geom_friction[ids, 0])
    from qarl_bench.envs.perturbation import nominal_dynamics

    values = nominal_dynamics(model, p)
    return None if values is None else _same(values)


def nominal_values(config: dict[str, Any], registry: Registry) -> dict[str, float | None]:
    """parameter -> its nominal value in the environment of one stored trial config (built by
    ``registry``'s component where the value is read from the model)."""
    decl = _decl(config)
    if decl is None:
        return {}
    out: dict[str, float | None] = {name: 1.0 if p.mode == "scale" else 0.0 if p.kind in NOISES
                                    else None for name, p in decl.robustness.items()}
    absolute = {n: p for n, p in decl.robustness.items() if p.mode == "absolute"
                and p.kind in UNITS and p.kind not in NOISES}
    if not absolute:
        return out
    with built_model(decl, registry) as model:
        for name, p in absolute.items():
            try:
                out[name] = _from_model(model, p) if model is not None else None
            except Exception:  # noqa: BLE001 - a parameter this reader does not understand
                out[name] = None
    return out
