"""``finger-spin``: dm_control's finger/spin as a two-player task.

The protagonist drives the two-link finger and is paid for spinning the free body (the spinner)
fast; the adversary applies a torque of up to 0.5 N m to the spinner about the hinge's axis (world
y), so it can brake or reverse the spin. Robustness: the spinner's mass (nominal 2.46 kg, inertia
scaled with it) and the finger's two links' masses together (x 0.5 to 1.5).

A preset on the host's dm_control backend: ``build`` is left out, so the backend named in
``defaults["component"]`` builds the environment, checks the suite entry (body names, robustness
parameters, located at FILE:LINE:COL) and bounds the reward (1 per step).
"""

from qarl_bench import EnvironmentComponent, hookimpl


@hookimpl
def register_environments(registry):
    registry.add_environment(EnvironmentComponent(
        name="finger-spin",
        description="finger-spin (the adversary brakes the spinner: torque about y; 0.5 N m)",
        defaults={
            "component": "dm_control", "task": "finger/spin",
            "adversary": {"bodies": {"spinner": ["ty"]}, "bound": 0.5},
            "robustness": {
                "spinner_mass": {"kind": "mass", "body": "spinner", "range": [1.0, 4.0], "points": 7},
                "finger_mass": {"kind": "mass", "bodies": ["proximal", "distal"], "mode": "scale",
                                "range": [0.5, 1.5], "points": 5},
            },
        },
        tags=("dm_control", "finger-spin"),
    ))
