"""validate(decl) names every bad task, body, geom, field or option with its path and the valid names."""

from qarl_bench.api import EnvironmentDecl
from qarl_bench.envs.components import validate_dm_control, validate_gymnasium


def _decl(**data):
    return EnvironmentDecl.model_validate({"id": "e", "component": "dm_control",
                                           "task": "cheetah/run", **data})


def test_misspelled_body_lists_valid_bodies_with_did_you_mean():
    problems = validate_dm_control(_decl(adversary={"bodies": {"torso": ["x"], "torsoo": ["x"]}}))
    assert len(problems) == 1
    path, message = problems[0]
    assert path == ("adversary", "bodies", "torsoo")
    assert "did you mean 'torso'?" in message
    for body in ("torso", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"):
        assert body in message
    assert "world" not in message


def test_per_body_bound_for_an_unpushed_body():
    problems = validate_dm_control(_decl(adversary={"bodies": {"torso": ["x"]},
                                                    "bound": {"torso": 1.0, "bfoot": 2.0}}))
    assert [p for p, _ in problems] == [("adversary", "bound", "bfoot")]


def test_unknown_dm_control_task_and_domain():
    [(path, message)] = validate_dm_control(_decl(task="cheetah/runn"))
    assert path == ("task",) and "did you mean 'cheetah/run'?" in message and "cheetah/run" in message
    [(path, message)] = validate_dm_control(_decl(task="cheeta/run"))
    assert path == ("task",) and "walker/walk" in message


def test_unknown_gymnasium_id():
    decl = EnvironmentDecl(id="g", component="gymnasium", task="HalfCheeta-v5")
    [(path, message)] = validate_gymnasium(decl)
    assert path == ("task",) and "did you mean 'HalfCheetah-v5'?" in message and "Hopper-v5" in message


def test_unknown_robustness_body_geom_field_and_element():
    problems = dict(validate_dm_control(_decl(robustness={
        "m": {"kind": "mass", "body": "torsoo", "range": [1, 2]},
        "a": {"kind": "mass", "bodies": ["torso", "bfot"], "range": [1, 2]},
        "f": {"kind": "friction", "geoms": ["ground", "bfoott"], "range": [0.1, 1]},
        "x": {"kind": "field", "field": "geom_frictio", "range": [0.1, 1]},
        "e": {"kind": "field", "field": "geom_friction", "body": "torsoo", "index": 0,
              "range": [0.1, 1]},
        "i": {"kind": "field", "field": "body_mass", "index": 1, "range": [0.1, 1]},
        "w": {"kind": "option", "field": "wind", "range": [0, 1]},
    })))
    assert "did you mean 'torso'?" in problems[("robustness", "m", "body")]
    assert "did you mean 'bfoot'?" in problems[("robustness", "a", "bodies", 1)]
    assert "did you mean 'bfoot'?" in problems[("robustness", "f", "geoms", 1)]
    assert "did you mean 'geom_friction'?" in problems[("robustness", "x", "field")]
    assert "unknown geom 'torsoo'" in problems[("robustness", "e", "body")]
    assert ("robustness", "i", "index") in problems
    assert "none" in problems[("robustness", "w", "field")]
    assert len(problems) == 7


def test_unknown_option_and_good_decls():
    [(path, message)] = validate_dm_control(_decl(options={"upright": 0.0}))
    assert path == ("options", "upright") and "upright_termination" in message
    good = _decl(adversary={"bodies": {"torso": ["x", "tz"]}, "bound": 2.0}, robustness={
        "g": {"kind": "field", "field": "geom_friction", "body": "bfoot", "index": 0,
              "range": [0.1, 1]},
        "gravity": {"kind": "field", "field": "opt.gravity", "index": None, "range": [0.9, 1.1],
                    "mode": "scale"},
    })
    assert validate_dm_control(good) == []
    decl = EnvironmentDecl(id="g", component="gymnasium", task="Hopper-v5",
                           adversary={"bodies": {"foot": ["x"], "torso": ["z"]}})
    assert validate_gymnasium(decl) == []
    decl = EnvironmentDecl(id="g", component="gymnasium", task="Hopper-v5", options={"nope": 1})
    [(path, _)] = validate_gymnasium(decl)
    assert path == ("options",)
