"""Tasks qarl-bench adds to dm_control's suite, built from the suite's own models and task classes.

- ``pendulum/swingup_paper``: the paper's pendulum, a 0.1 kg pole with a 1 kg end mass. The suite's
  pole is a massless capsule with a 1 kg sphere in the same body; here the capsule weighs 0.1 kg and the
  sphere is a welded child body ``mass``, so each mass can be perturbed on its own.
- ``quadruped/reach_goal``: the quadruped walks to a goal sphere at (10, 0) (see navigation.py).
"""

from __future__ import annotations

from collections.abc import Callable

from dm_control.rl import control
from dm_control.suite import common, pendulum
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


def _reach_goal(random=None, time_limit=float("inf")) -> control.Environment:
    from qarl_bench.envs.navigation import reach_goal  # quadruped model edits live there

    return reach_goal(random=random, time_limit=time_limit)


EXTRA_TASKS: dict[str, Callable[..., control.Environment]] = {
    "pendulum/swingup_paper": pendulum_swingup_paper,
    "quadruped/reach_goal": _reach_goal,
}
