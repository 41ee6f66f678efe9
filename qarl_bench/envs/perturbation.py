"""Physical perturbations for evaluation: set model values, and put the nominal ones back exactly.

Kinds (``PerturbationDecl.kind``):
- ``mass``: ``body_mass`` of ``body`` (or of each of ``bodies``). With ``inertia=True`` the body's
  ``body_inertia`` is scaled by the same factor as its mass (a uniformly denser body); with
  ``inertia=False`` only the mass changes (inertia stays nominal).
- ``friction``: the sliding coefficient (``geom_friction[:, 0]``) of ``geoms``, or of every geom.
- ``gear``: the first gear component (``actuator_gear[:, 0]``, the force or torque per unit of control
  of a joint or tendon actuator) of ``actuators``, or of every actuator.
- ``damping``: ``dof_damping`` of every dof of ``joints`` (a free joint has 6, a ball 3, a hinge or
  slide 1), or of every dof of the model.
- ``gravity``: ``opt.gravity``; ``scale`` multiplies the nominal vector, ``absolute`` sets its
  magnitude (m/s^2) along the nominal direction.
- ``field``: any MjModel array by name (``field``, e.g. ``geom_friction``, or ``opt.gravity``), the
  element named ``body`` (a name of the object the field's prefix says, e.g. a geom for ``geom_*``; a
  joint for ``dof_*``; or a plain integer) or every element, and optionally column ``index``.
- ``option``: a setting of the environment itself (``field`` names it, e.g. the navigation task's
  ``wind``); the environment applies it.
- ``observation_noise`` / ``action_noise``: the value is a standard deviation sigma. The environment
  adds N(0, sigma^2) to each dimension of the observation it returns (at reset and every step), or to
  the protagonist's action in [-1, 1] before it is mapped onto the actuators (then clipped to
  [-1, 1]). Each noise draws from its own generator, seeded at every reset from the episode's seed
  and the noise's kind: an episode's noise depends only on its seed and sigma, never on the other
  environments of a batch. Sigma 0 (or no noise declared) leaves every number as it was.

``mode="absolute"`` sets the value itself; ``mode="scale"`` multiplies the nominal value (for
``friction`` over all geoms, each geom's own nominal). Nominal values are those of the loaded model.
After a mass change ``mj_setConst`` recomputes the derived constants (subtree masses, inverse weights,
``actuator_acc0``...) so the simulation is consistent with the new mass; ``recompute_constants=False``
skips it, as the QARL authors' code does; a gear change recomputes them too, ``actuator_acc0``
depending on the gear, (the dynamics use the new mass, sensors that read the
constants, such as ``subtreelinvel``, the nominal subtree mass). ``restore()`` copies back a
snapshot, taken at load, of every float array of the model, so nothing computed from a perturbed value
survives it: a restored model is bit for bit the loaded one.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import mujoco
import numpy as np

from qarl_bench.api import PerturbationDecl
from qarl_bench.errors import UserError, did_you_mean

Problem = tuple[tuple[str | int, ...], str]

NOISE_STREAMS = {"observation_noise": 0x6F62735F6E, "action_noise": 0x6163745F6E}
"""Each noise kind's own seed stream: its generator is SeedSequence([episode seed, stream])."""

# Field prefix -> the MuJoCo object whose names address the field's rows.
_PREFIX_OBJECT = {
    "body": mujoco.mjtObj.mjOBJ_BODY,
    "jnt": mujoco.mjtObj.mjOBJ_JOINT,
    "dof": mujoco.mjtObj.mjOBJ_JOINT,  # dof rows are found through their joint
    "geom": mujoco.mjtObj.mjOBJ_GEOM,
    "site": mujoco.mjtObj.mjOBJ_SITE,
    "cam": mujoco.mjtObj.mjOBJ_CAMERA,
    "light": mujoco.mjtObj.mjOBJ_LIGHT,
    "mesh": mujoco.mjtObj.mjOBJ_MESH,
    "hfield": mujoco.mjtObj.mjOBJ_HFIELD,
    "mat": mujoco.mjtObj.mjOBJ_MATERIAL,
    "pair": mujoco.mjtObj.mjOBJ_PAIR,
    "eq": mujoco.mjtObj.mjOBJ_EQUALITY,
    "tendon": mujoco.mjtObj.mjOBJ_TENDON,
    "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
    "sensor": mujoco.mjtObj.mjOBJ_SENSOR,
}
_COUNT = {"body": "nbody", "jnt": "njnt", "dof": "nv", "geom": "ngeom", "site": "nsite",
          "cam": "ncam", "light": "nlight", "mesh": "nmesh", "hfield": "nhfield", "mat": "nmat",
          "pair": "npair", "eq": "neq", "tendon": "ntendon", "actuator": "nu", "sensor": "nsensor"}


def names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(count)]


def body_names(model: mujoco.MjModel) -> list[str]:
    """Names of body ids 0..nbody-1 (0 is the world)."""
    return names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)


def _float_fields(obj) -> list[str]:
    out = []
    for name in dir(obj):
        if name.startswith("_"):
            continue
        try:
            value = getattr(obj, name)
        except Exception:  # noqa: BLE001 - some attributes raise for absent features
            continue
        if isinstance(value, np.ndarray) and value.dtype.kind == "f" and value.size:
            out.append(name)
    return out


def _field_target(model: mujoco.MjModel, field: str):
    """(owner, attribute) of a field: ``opt.x`` lives on ``model.opt``, others on the model."""
    if field.startswith("opt."):
        return model.opt, field[4:]
    return model, field


def _resolve_field(model, decl: PerturbationDecl, path) -> tuple[Callable | None, list[Problem]]:
    """A function value -> None writing the field, or the problems that prevent it."""
    owner, attr = _field_target(model, decl.field or "")
    nominal = getattr(owner, attr, None) if attr else None
    if nominal is None or isinstance(nominal, (str, bytes)) or callable(nominal):
        valid = sorted(_float_fields(model)) + sorted("opt." + f for f in _float_fields(model.opt))
        return None, [
            (path + ("field",), f"unknown MjModel field {decl.field!r}"
             f"{did_you_mean(decl.field or '', valid)}; numeric fields: " + ", ".join(valid))
        ]
    if not isinstance(nominal, np.ndarray):  # a scalar option such as opt.timestep
        if decl.body is not None or decl.index is not None:
            return None, [(path + ("field",), f"{decl.field!r} is a scalar: give no element/index")]
        base = float(nominal)

        def set_scalar(value: float) -> None:
            setattr(owner, attr, value if decl.mode == "absolute" else base * value)

        return set_scalar, []
    nominal = nominal.copy()
    rows: slice | int = slice(None)
    if decl.body is not None:
        if decl.body.lstrip("-").isdigit():
            rows = int(decl.body)
            if not -nominal.shape[0] <= rows < nominal.shape[0]:
                return None, [(path + ("body",), f"element {rows} out of range 0..{nominal.shape[0] - 1}")]
        else:
            prefix = attr.split("_", 1)[0]
            obj = _PREFIX_OBJECT.get(prefix)
            if obj is None:
                return None, [(path + ("body",), f"field {decl.field!r} has no named elements")]
            count = model.njnt if prefix == "dof" else getattr(model, _COUNT[prefix])
            choices = names(model, obj, count)
            if decl.body not in choices:
                valid = ", ".join(c for c in choices if c)
                return None, [(path + ("body",), f"unknown {prefix} {decl.body!r}"
                               f"{did_you_mean(decl.body, choices)}; valid: {valid}")]
            rows = choices.index(decl.body)
            if prefix == "dof":
                rows = int(model.jnt_dofadr[rows])
    index: tuple = (rows,)
    if decl.index is not None:
        if nominal.ndim != 2 or not 0 <= decl.index < nominal.shape[1]:
            return None, [(path + ("index",), f"index {decl.index} is not a column of {decl.field!r} "
                           f"(shape {nominal.shape})")]
        index = (rows, decl.index)
    array = getattr(owner, attr)

    def set_field(value: float) -> None:
        array[index] = value if decl.mode == "absolute" else nominal[index] * value

    return set_field, []


def _resolve(model, decl: PerturbationDecl, path) -> tuple[Callable | None, list[Problem]]:
    if decl.kind == "mass":
        targets = list(decl.bodies or ()) + ([decl.body] if decl.body else [])
        if not targets:
            return None, [(path, "a mass perturbation needs 'body' or 'bodies'")]
        valid = body_names(model)[1:]
        problems = [
            (path + (("body",) if b == decl.body else ("bodies", (decl.bodies or ()).index(b))),
             f"unknown body {b!r}{did_you_mean(b, valid)}; valid bodies: " + ", ".join(valid))
            for b in targets if b not in valid
        ]
        if problems:
            return None, problems
        ids = np.array([valid.index(b) + 1 for b in targets])
        mass0 = model.body_mass[ids].copy()
        inertia0 = model.body_inertia[ids].copy()
        if np.any(mass0 <= 0):
            return None, [(path, "cannot perturb a massless body")]

        def set_mass(value: float) -> None:
            mass = np.full_like(mass0, value) if decl.mode == "absolute" else mass0 * value
            model.body_mass[ids] = mass
            if decl.inertia:
                model.body_inertia[ids] = inertia0 * (mass / mass0)[:, None]

        return set_mass, []
    if decl.kind == "friction":
        geoms = names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)
        if decl.geoms is None:
            ids = np.arange(model.ngeom)
        else:
            problems = [
                (path + ("geoms", i), f"unknown geom {g!r}{did_you_mean(g, geoms)}; valid geoms: "
                 + ", ".join(n for n in geoms if n))
                for i, g in enumerate(decl.geoms) if g not in geoms
            ]
            if problems:
                return None, problems
            ids = np.array([geoms.index(g) for g in decl.geoms])
        sliding0 = model.geom_friction[ids, 0].copy()

        def set_friction(value: float) -> None:
            model.geom_friction[ids, 0] = value if decl.mode == "absolute" else sliding0 * value

        return set_friction, []
    if decl.kind == "gear":
        return _resolve_gear(model, decl, path)
    if decl.kind == "damping":
        return _resolve_damping(model, decl, path)
    if decl.kind == "gravity":
        return _resolve_gravity(model, decl, path)
    if decl.kind == "field":
        if not decl.field:
            return None, [(path, "a field perturbation needs 'field'")]
        return _resolve_field(model, decl, path)
    return None, []  # "option" and the noises: the environment handles them


def _named(model, obj: mujoco.mjtObj, count: int, wanted, what: str, key: str, path):
    """The ids of ``wanted`` (names, or indices where a model leaves them unnamed; None: all
    ``count``), or the problems of the unknown ones."""
    if wanted is None:
        return np.arange(count), []
    choices = names(model, obj, count)
    valid = ", ".join(c for c in choices if c) or "none"
    if not all(choices):
        valid += f" (by index, 0..{count - 1}, for the unnamed)"
    problems, ids = [], []
    for i, n in enumerate(wanted):
        if isinstance(n, int) and 0 <= n < count:
            ids.append(n)
        elif isinstance(n, str) and n in choices:
            ids.append(choices.index(n))
        else:
            hint = did_you_mean(n, choices) if isinstance(n, str) else ""
            problems.append((path + (key, i), f"unknown {what} {n!r}{hint}; valid {what}s: {valid}"))
    return (None if problems else np.array(ids)), problems


def _scaled(array: np.ndarray, index, decl: PerturbationDecl) -> Callable[[float], None]:
    nominal = array[index].copy()

    def write(value: float) -> None:
        array[index] = value if decl.mode == "absolute" else nominal * value

    return write


def _gear_ids(model, decl: PerturbationDecl, path) -> tuple[np.ndarray | None, list[Problem]]:
    return _named(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu, decl.actuators, "actuator",
                  "actuators", path)


def _damping_dofs(model, decl: PerturbationDecl, path) -> tuple[np.ndarray | None, list[Problem]]:
    joints, problems = _named(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt, decl.joints, "joint",
                              "joints", path)
    if problems:
        return None, problems
    every = decl.joints is None
    return (np.arange(model.nv) if every else np.flatnonzero(np.isin(model.dof_jntid, joints))), []


def nominal_dynamics(model: mujoco.MjModel, decl: PerturbationDecl) -> np.ndarray | None:
    """The loaded values a gear, damping or gravity parameter sets (gravity: its magnitude), or None
    for another kind or a declaration this model does not have."""
    if decl.kind == "gravity":
        return np.array([np.linalg.norm(model.opt.gravity)])
    if decl.kind == "gear":
        ids, problems = _gear_ids(model, decl, ())
        return None if problems else model.actuator_gear[ids, 0].copy()
    if decl.kind == "damping":
        dofs, problems = _damping_dofs(model, decl, ())
        return None if problems else model.dof_damping[dofs].copy()
    return None


def _resolve_gear(model, decl: PerturbationDecl, path) -> tuple[Callable | None, list[Problem]]:
    if model.nu == 0:
        return None, [(path + ("kind",), "this model has no actuators, so no gear to change")]
    ids, problems = _gear_ids(model, decl, path)
    if problems:
        return None, problems
    return _scaled(model.actuator_gear, (ids, 0), decl), []


def _resolve_damping(model, decl: PerturbationDecl, path) -> tuple[Callable | None, list[Problem]]:
    dofs, problems = _damping_dofs(model, decl, path)
    if problems:
        return None, problems
    if not dofs.size:
        return None, [(path + ("joints",) if decl.joints else path + ("kind",),
                       "no degree of freedom to damp")]
    return _scaled(model.dof_damping, dofs, decl), []


def _resolve_gravity(model, decl: PerturbationDecl, path) -> tuple[Callable | None, list[Problem]]:
    gravity0 = model.opt.gravity.copy()
    norm = float(np.linalg.norm(gravity0))
    if decl.mode == "absolute" and norm == 0:
        return None, [(path + ("mode",), "the model has no gravity, so no direction to set its "
                       "magnitude along; give the vector's components with kind: field, "
                       "field: opt.gravity")]

    def set_gravity(value: float) -> None:
        model.opt.gravity[...] = gravity0 * (value / norm if decl.mode == "absolute" else value)

    return set_gravity, []


def perturbation_problems(
    model: mujoco.MjModel, decls: Mapping[str, PerturbationDecl], options: tuple[str, ...] = ()
) -> list[Problem]:
    """Unknown bodies, geoms, fields or options of every robustness parameter."""
    problems: list[Problem] = []
    noises: dict[str, str] = {}
    for name, decl in decls.items():
        path = ("robustness", name)
        if decl.kind in NOISE_STREAMS:
            if decl.kind in noises:
                problems.append((path + ("kind",), f"{decl.kind} is already declared as "
                                 f"{noises[decl.kind]!r}: one sigma per noise"))
            noises.setdefault(decl.kind, name)
            continue
        if decl.kind == "option":
            if decl.field not in options:
                problems.append(
                    (path + ("field",), f"unknown option {decl.field!r}"
                     f"{did_you_mean(decl.field or '', options)}; this environment's options: "
                     + (", ".join(options) or "none"))
                )
            continue
        problems += _resolve(model, decl, path)[1]
    return problems


class Perturbations:
    """The robustness parameters of one environment, compiled against its model."""

    def __init__(
        self,
        model: mujoco.MjModel,
        decls: Mapping[str, PerturbationDecl],
        set_option: Callable[[str, float | None], None] | None = None,
        options: tuple[str, ...] = (),
    ):
        problems = perturbation_problems(model, decls, options)
        if problems:
            path, message = problems[0]
            raise UserError(f"{'.'.join(map(str, path))}: {message}")
        self.model = model
        self.decls = dict(decls)
        self._set_option = set_option
        self._setters = {name: _resolve(model, d, ("robustness", name))[0] for name, d in decls.items()}
        self._nominal = {f: getattr(model, f).copy() for f in _float_fields(model)}
        self._nominal_opt = {f: getattr(model.opt, f).copy() for f in _float_fields(model.opt)}
        self._nominal_opt_scalars = {
            f: getattr(model.opt, f) for f in dir(model.opt)
            if not f.startswith("_") and isinstance(getattr(model.opt, f), int | float)
        }
        for decl in decls.values():  # a declared integer field (e.g. geom_condim) is kept too
            field = decl.field or ""
            if decl.kind == "field" and not field.startswith("opt.") and field not in self._nominal:
                self._nominal[field] = getattr(model, field).copy()
        self._scratch = mujoco.MjData(model)  # mj_setConst clobbers the data it is given
        self.dirty = False
        self._sigma: dict[str, float] = {}  # noise kind -> its sigma, while one is set above 0
        self._rng: dict[str, np.random.Generator] = {}
        self._seed = 0

    def reseed(self, seed: int) -> None:
        """At every reset: each active noise restarts its own stream from the episode's seed."""
        self._seed = int(seed)
        self._rng = {kind: self._generator(kind) for kind in self._sigma}

    def _generator(self, kind: str) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self._seed, NOISE_STREAMS[kind]]))

    def observe(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the policies see it: with observation noise, if any is set."""
        sigma = self._sigma.get("observation_noise")
        if sigma is None:
            return obs
        return obs + sigma * self._rng["observation_noise"].standard_normal(obs.shape)

    def act(self, action: np.ndarray) -> np.ndarray:
        """The protagonist's action in [-1, 1] as executed: with action noise, if any is set."""
        sigma = self._sigma.get("action_noise")
        if sigma is None:
            return action
        noisy = action + sigma * self._rng["action_noise"].standard_normal(np.shape(action))
        return np.clip(noisy, -1.0, 1.0)

    def perturb(self, values: Mapping[str, float]) -> None:
        unknown = [name for name in values if name not in self.decls]
        if unknown:
            raise KeyError(f"unknown robustness parameter(s) {unknown}; declared: {list(self.decls)}")
        set_const = False
        for name, value in values.items():
            decl = self.decls[name]
            if decl.kind in NOISE_STREAMS:
                if value < 0:
                    raise ValueError(f"{name}: a noise sigma cannot be negative, got {value}")
                if value > 0:
                    self._sigma[decl.kind] = float(value)
                    self._rng.setdefault(decl.kind, self._generator(decl.kind))
                else:
                    self._sigma.pop(decl.kind, None)
            elif decl.kind == "option":
                self._set_option(decl.field, float(value))
            else:
                self._setters[name](float(value))
            set_const |= decl.kind in ("mass", "gear", "field") and decl.recompute_constants
            self.dirty = True
        if set_const:
            mujoco.mj_setConst(self.model, self._scratch)

    def restore(self) -> None:
        if not self.dirty:
            return
        for field, value in self._nominal.items():
            getattr(self.model, field)[...] = value
        for field, value in self._nominal_opt.items():
            getattr(self.model.opt, field)[...] = value
        for field, value in self._nominal_opt_scalars.items():
            setattr(self.model.opt, field, value)
        for decl in self.decls.values():
            if decl.kind == "option":
                self._set_option(decl.field, None)
        self._sigma.clear()
        self._rng.clear()
        self.dirty = False
