"""What ``recompute_constants`` changes: the speed MuJoCo's ``subtreelinvel`` sensor reports, which the
cheetah, walker and hopper rewards read, against the subtree's true centre-of-mass speed, after a torso
mass change with (our default) and without (the QARL authors' code) ``mj_setConst``.

    PYTHONPATH=. python benchmarks/mass_constants.py [preset] [mass ...]

Same random actions both ways; prints reported / true speed (1.0: the sensor tells the truth).
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np

from qarl_bench.api import EnvironmentDecl
from qarl_bench.registry import build_registry


def speed_ratio(preset: str, mass: float, recompute: bool, steps: int = 300) -> float:
    component = build_registry().get("environment", preset)
    defaults = dict(component.defaults)
    robustness = {k: dict(v) for k, v in defaults["robustness"].items()}
    robustness["torso_mass"]["recompute_constants"] = recompute
    decl = EnvironmentDecl.model_validate({**defaults, "id": preset, "robustness": robustness})
    env = component.build(decl, steps)
    physics = env.physics
    model, data = physics.model.ptr, physics.data.ptr
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    sensor = next(i for i in range(model.nsensor)
                  if model.sensor_type[i] == mujoco.mjtSensor.mjSENS_SUBTREELINVEL)
    adr = model.sensor_adr[sensor]
    subtree = [b for b in range(1, model.nbody) if _descends(model, b, torso)]
    rng = np.random.default_rng(0)
    env.perturb({"torso_mass": mass})
    try:
        env.reset(0)
        reported, true = [], []
        velocity = np.zeros(6)
        for t in range(steps):
            env.step(rng.uniform(-1, 1, env.spec.protagonist_action_dim), None)
            if t < 50:
                continue
            reported.append(abs(data.sensordata[adr]))
            momentum = 0.0
            for b in subtree:
                mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, velocity, 0)
                momentum += model.body_mass[b] * velocity[3]
            true.append(abs(momentum / model.body_mass[subtree].sum()))
    finally:
        env.restore()
        env.close()
    return float(np.mean(reported) / np.mean(true))


def _descends(model, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = model.body_parentid[body]
    return False


def main(argv: list[str]) -> None:
    preset = argv[0] if argv else "cheetah-run"
    masses = [float(m) for m in argv[1:]] or [9.0, 3.0]
    for mass in masses:
        row = [f"{speed_ratio(preset, mass, recompute):.3f}" for recompute in (True, False)]
        print(f"{preset} torso {mass:g} kg: reported/true speed, recomputed {row[0]}, "
              f"authors' (not recomputed) {row[1]}")


if __name__ == "__main__":
    main(sys.argv[1:])
