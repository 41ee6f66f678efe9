"""Tasks qarl-bench adds to dm_control's suite, built from the suite's own models and task classes.

- ``pendulum/swingup_paper``: the paper's pendulum, a 0.1 kg pole with a 1 kg end mass. The suite's
  pole is a massless capsule with a 1 kg sphere in the same body; here the capsule weighs 0.1 kg and the
  sphere is a welded child body ``mass``, so each mass can be perturbed on its own.
- ``quadruped/reach_goal``: the quadruped walks to a goal sphere at (10, 0) (described in
  navigation.py, whose ``NavigationEnv`` adds the wind); its model, Task and the quadruped's start
  states (``upright_start``, ``initial_start``, also the quadruped presets' ``start`` option) are here.
"""

from __future__ import annotations

import collections
from collections.abc import Callable

import numpy as np
from dm_control.rl import control
from dm_control.suite import base, common, pendulum, quadruped
from dm_control.utils import xml_tools
from lxml import etree


def _pendulum_paper_xml() -> bytes:
    root = etree.XML(common.read_model("pendulum.xml"), etree.XMLParser(remove_blank_text=True))
    pole = xml_tools.find_element(root, "body", "pole")
    xml_tools.find_element(root, "geom", "pole").attrib["mass"] = "0.1"
    sphere = xml_tools.find_element(root, "geom", "mass")
    pole.remove(sphere)
    end = etree.SubElement(pole, "body", name="mass", pos=sphere.attrib.pop("pos"))
    end.append(sphere)
    return etree.tostring(root, pretty_print=True)


def pendulum_swingup_paper(random=None, time_limit=float("inf")) -> control.Environment:
    physics = pendulum.Physics.from_xml_string(_pendulum_paper_xml(), common.ASSETS)
    return control.Environment(physics, pendulum.SwingUp(random=random), time_limit=time_limit)


GOAL = (10.0, 0.0)
WIND_PATCH = (4.0, 8.0)
SUCCESS_DISTANCE = 1.0
REWARD_SCALE = 5.0  # the reward per step at the goal, upright


def _model_xml() -> bytes:
    root = etree.XML(quadruped.make_model(floor_size=20), etree.XMLParser(remove_blank_text=True))
    world = root.find("worldbody")
    etree.SubElement(world, "site", name="goal", type="sphere", size="1",
                     pos=f"{GOAL[0]} {GOAL[1]} 0.5", rgba="0 .8 0 .3")
    lo, hi = WIND_PATCH
    etree.SubElement(world, "site", name="wind_patch", type="box", size=f"{(hi - lo) / 2} 3 .01",
                     pos=f"{(hi + lo) / 2} 0 .01", rgba=".5 .5 1 .2")
    return etree.tostring(root, pretty_print=True)


def upright_start(task: base.Task, physics) -> None:
    """Start upright at the origin with a random heading (the suite's quadruped tasks draw a random
    3-D orientation instead, so with ``upright <= 0`` termination about half their episodes end at
    the first step)."""
    heading = task.random.uniform(0, 2 * np.pi)
    orientation = np.array([np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)])
    quadruped._find_non_contacting_height(physics, orientation)
    base.Task.initialize_episode(task, physics)


def initial_start(task: base.Task, physics) -> None:
    """Start at the model's initial pose: upright at the origin, facing +x (toward the goal of the
    navigation task), every joint at its reference position, at rest; the same state every episode.
    This is how the QARL code starts its quadruped tasks (it skips the suite's random orientation)."""
    base.Task.initialize_episode(task, physics)  # the physics was reset to qpos0 just before


class ReachGoal(base.Task):
    """Walk to the goal sphere; reward falls off exponentially with the distance to it."""

    def initialize_episode(self, physics):
        upright_start(self, physics)

    def get_observation(self, physics):
        obs = collections.OrderedDict(quadruped._common_observations(physics))
        torso_frame = physics.named.data.xmat["torso"].reshape(3, 3)
        to_goal = physics.named.data.site_xpos["goal"] - physics.named.data.xpos["torso"]
        obs["goal"] = to_goal.dot(torso_frame)
        return obs

    def get_reward(self, physics):
        return quadruped._upright_reward(physics) * REWARD_SCALE * np.exp(-0.2 * goal_distance(physics))


def goal_distance(physics) -> float:
    return float(np.linalg.norm(physics.named.data.xpos["torso"][:2] - np.asarray(GOAL)))


def reach_goal(random=None, time_limit=float("inf")) -> control.Environment:
    physics = quadruped.Physics.from_xml_string(_model_xml(), common.ASSETS)
    return control.Environment(physics, ReachGoal(random=random), time_limit=time_limit,
                               control_timestep=0.02)


EXTRA_TASKS: dict[str, Callable[..., control.Environment]] = {
    "pendulum/swingup_paper": pendulum_swingup_paper,
    "quadruped/reach_goal": reach_goal,
}
