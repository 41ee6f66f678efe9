"""The paper's tasks and RARL's gymnasium tasks as partial EnvironmentDecls (PAPER.md's tables).

dm_control presets: the adversary and robustness parameters of the QARL code (absolute values, 11
points, both ends included). Masses change alone (``inertia: false``), as setting ``body_mass`` does;
the nominal values are the loaded model's (e.g. cheetah torso 6.25 kg). Gymnasium presets: RARL's
adversaries, 5.0 N per axis, and its robustness tests, torso (or pole) mass and every geom's sliding
friction scaled 0.5 - 1.5. Swimmer is planar, so its "3-D" push is x, y and the torque about z.
"""

from __future__ import annotations

from typing import Any


def _mass(body: str | list[str], low: float, high: float, mode: str = "absolute") -> dict:
    where = {"bodies": body} if isinstance(body, list) else {"body": body}
    return {"kind": "mass", **where, "inertia": False, "mode": mode, "range": [low, high],
            "points": 11}


def _friction(low: float, high: float, mode: str = "absolute") -> dict:
    return {"kind": "friction", "mode": mode, "range": [low, high], "points": 11}


def _adversary(bodies: list[str], axes: list[str], bound: float) -> dict:
    return {"bodies": {b: list(axes) for b in bodies}, "bound": bound}


# name -> (task, pushed bodies, axes, bound, robustness, description)
_DM: dict[str, tuple[str, list[str], list[str], float, dict, str]] = {}


def _dm(names: list[str], tasks: list[str], bodies, axes, bound, robustness, what: str) -> None:
    for name, task in zip(names, tasks, strict=True):
        _DM[name] = (task, bodies, axes, bound, robustness, f"{name} ({what})")


_CHEETAH = {"torso_mass": _mass("torso", 3, 9), "friction": _friction(0.1, 1.9)}
_WALKER = {"torso_mass": _mass("torso", 5, 15), "friction": _friction(0.1, 1.3)}
_HOPPER = {"torso_mass": _mass("torso", 1, 9), "friction": _friction(0.1, 1.9)}
_QUADRUPED = {"torso_mass": _mass("torso", 65, 75), "friction": _friction(0.95, 1.05)}
_dm(["cheetah-run"], ["cheetah/run"], ["torso", "bfoot", "ffoot"], ["x", "z"], 1.0, _CHEETAH,
    "push torso and feet in x, z; 1.0 N")
_dm(["walker-walk", "walker-run", "walker-stand"], ["walker/walk", "walker/run", "walker/stand"],
    ["right_foot", "left_foot"], ["x", "z"], 1.0, _WALKER, "push both feet in x, z; 1.0 N")
_dm(["hopper-hop", "hopper-stand"], ["hopper/hop", "hopper/stand"], ["foot"], ["x", "z"], 1.0,
    _HOPPER, "push the foot in x, z; 1.0 N")
_dm(["cartpole-balance", "cartpole-balance_sparse"], ["cartpole/balance", "cartpole/balance_sparse"],
    ["pole_1"], ["x", "z"], 2.0,
    {"pole_mass": _mass("pole_1", 1, 20), "cart_mass": _mass("cart", 0.5, 1.5)},
    "push the pole in x, z; 2.0 N")
_dm(["cartpole-swingup", "cartpole-swingup_sparse"], ["cartpole/swingup", "cartpole/swingup_sparse"],
    ["pole_1"], ["x", "z"], 2.0,
    {"pole_mass": _mass("pole_1", 0.05, 0.15), "cart_mass": _mass("cart", 0.5, 1.5)},
    "push the pole in x, z; 2.0 N")
_dm(["pendulum-swingup"], ["pendulum/swingup_paper"], ["pole"], ["x", "z"], 1.0,
    {"pole_mass": _mass("pole", 0.05, 0.15), "end_mass": _mass("mass", 0.5, 1.5)},
    "0.1 kg pole, 1 kg end mass; push the pole in x, z; 1.0 N")
_dm(["acrobot-swingup", "acrobot-swingup_sparse"], ["acrobot/swingup", "acrobot/swingup_sparse"],
    ["upper_arm"], ["x", "z"], 1.0, {"arm_mass": _mass(["upper_arm", "lower_arm"], 0.95, 1.05)},
    "push the upper arm in x, z; 1.0 N")
_dm(["reacher-easy", "reacher-hard"], ["reacher/easy", "reacher/hard"], ["arm"], ["x", "y"], 0.1,
    {"arm_mass": _mass("arm", 0.02, 0.06), "hand_mass": _mass("hand", 0.02, 0.05)},
    "push the arm in x, y; 0.1 N")
_dm(["ball_in_cup-catch"], ["ball_in_cup/catch"], ["ball"], ["x", "z"], 0.005,
    {"ball_mass": _mass("ball", 0.01, 0.11)}, "push the ball in x, z; 0.005 N")
_dm(["quadruped-walk", "quadruped-run"], ["quadruped/walk", "quadruped/run"], ["torso"],
    ["x", "z", "ty"], 10.0, _QUADRUPED, "push the torso in x, z, torque about y; 10 N; starts upright "
    "facing +x, ends when upside down")
_dm(["quadruped-reach-goal"], ["quadruped/reach_goal"], ["torso"], ["x", "z", "ty"], 10.0,
    _QUADRUPED, "walk to a goal at (10, 0), starting upright facing it; push the torso in x, z, torque "
    "about y; 10 N")

# name -> (gym id, pushed bodies, axes, mass body)
_GYM: dict[str, tuple[str, list[str], list[str], str]] = {
    "gym-halfcheetah-torso": ("HalfCheetah-v5", ["torso"], ["x", "z"], "torso"),
    "gym-halfcheetah-feet": ("HalfCheetah-v5", ["bfoot", "ffoot"], ["x", "z"], "torso"),
    "gym-halfcheetah-torso-feet": ("HalfCheetah-v5", ["torso", "bfoot", "ffoot"], ["x", "z"],
                                   "torso"),
    "gym-hopper-torso": ("Hopper-v5", ["torso"], ["x", "z"], "torso"),
    "gym-hopper-foot": ("Hopper-v5", ["foot"], ["x", "z"], "torso"),
    "gym-walker2d-torso": ("Walker2d-v5", ["torso"], ["x", "z"], "torso"),
    "gym-walker2d-feet": ("Walker2d-v5", ["foot", "foot_left"], ["x", "z"], "torso"),
    "gym-invertedpendulum-pole": ("InvertedPendulum-v5", ["pole"], ["x", "z"], "pole"),
    "gym-swimmer-torso": ("Swimmer-v5", ["torso"], ["x", "y", "tz"], "torso"),
}
RARL_BOUND = 5.0
# Quadruped presets start every episode at the model's initial pose, upright and facing +x (the goal
# of the navigation task), as the QARL code does; the suite's random 3-D orientation with "end when
# upside down" would end about half the episodes at their first step.
QUADRUPED_START = "initial"
WIND_TOTAL = 600.0  # N


def dm_control_presets() -> dict[str, tuple[dict[str, Any], str]]:
    """name -> (defaults, description) of every dm_control preset."""
    out = {}
    for name, (task, bodies, axes, bound, robustness, description) in _DM.items():
        defaults = {"id": name, "component": "dm_control", "task": task,
                    "adversary": _adversary(bodies, axes, bound), "robustness": robustness}
        if task.startswith("quadruped/"):
            defaults["options"] = {"start": QUADRUPED_START}
        out[name] = (defaults, description)
    # The wind pushes every body along +y; 600 N in total split evenly (see navigation.py).
    bodies = ["torso"] + [f"{part}_{leg}" for leg in ("front_left", "front_right", "back_right",
                                                      "back_left")
                          for part in ("hip", "knee", "ankle", "toe")]
    out["quadruped-navigation-wind"] = (
        {"id": "quadruped-navigation-wind", "component": "dm_control",
         "task": "quadruped/reach_goal", "options": {"wind": True, "start": QUADRUPED_START},
         "adversary": _adversary(bodies, ["y"], WIND_TOTAL / len(bodies)),
         "robustness": {"wind": {"kind": "option", "field": "wind",
                                 "range": [0.0, 4 * WIND_TOTAL], "points": 11}}},
        "quadruped-navigation-wind (reach a goal at (10, 0) against up to 600 N of +y wind "
        "in x in [4, 8])",
    )
    return out


def gymnasium_presets() -> dict[str, tuple[dict[str, Any], str]]:
    out = {}
    for name, (env_id, bodies, axes, mass_body) in _GYM.items():
        what = "+".join(bodies)
        defaults = {
            "id": name, "component": "gymnasium", "task": env_id,
            "adversary": _adversary(bodies, axes, RARL_BOUND),
            "robustness": {f"{mass_body}_mass": _mass(mass_body, 0.5, 1.5, "scale"),
                           "friction": _friction(0.5, 1.5, "scale")},
        }
        out[name] = (defaults, f"{env_id}, RARL's adversary on {what} ({', '.join(axes)}; 5 N)")
    return out
