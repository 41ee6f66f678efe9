"""``evaluation.threats``: the adversary each listed kind means for one environment.

An entry is a kind's name or a whole adversary declaration. ``force`` (a name, or ``{kind: force}``
without bodies) means the environment's own force adversary, else the one its component's defaults
(its preset) declare; ``action`` and ``observation`` alone mean their declarations' defaults. Pure
functions of the declarations (no physics): ``validate`` checks them, the worker builds from them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import TypeAdapter, ValidationError

from qarl_bench.api import AnyAdversaryDecl, EnvironmentDecl

_ADAPTER: TypeAdapter = TypeAdapter(AnyAdversaryDecl)


def threat_kind(entry: str | Mapping[str, Any]) -> str:
    return entry if isinstance(entry, str) else str(entry.get("kind", "force"))


def threat_label(entry: str | Mapping[str, Any]) -> str:
    """The entry's name in rows, tables and figures: its kind."""
    return threat_kind(entry)


def threat_declaration(entry: str | Mapping[str, Any], env: EnvironmentDecl,
                       defaults: Mapping[str, Any] | None = None) -> Any:
    """The adversary declaration an ``evaluation.threats`` entry means for ``env``.

    Raises ValueError with a message naming what is missing (e.g. a force adversary's bodies).
    """
    data: dict[str, Any] = {"kind": entry} if isinstance(entry, str) else dict(entry)
    if data.get("kind", "force") == "force" and "bodies" not in data:
        own = env.adversary if env.adversary is not None and env.adversary.kind == "force" else None
        preset = (defaults or {}).get("adversary")
        if own is not None:
            base = own.model_dump(mode="json")
        elif isinstance(preset, Mapping) and preset.get("kind", "force") == "force":
            base = dict(preset)
        else:
            raise ValueError(f"environment {env.id!r} declares no force adversary to evaluate "
                             "against: give the entry its bodies ({kind: force, bodies: ...})")
        data = {**base, **{k: v for k, v in data.items() if k != "kind"}}
    try:
        return _ADAPTER.validate_python(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"][1:]) or "entry"
        raise ValueError(f"{where}: {first['msg']}") from None


def threat_environment(entry: str | Mapping[str, Any], env: EnvironmentDecl,
                       defaults: Mapping[str, Any] | None = None) -> EnvironmentDecl:
    """``env`` with its adversary replaced by the entry's."""
    return env.model_copy(update={"adversary": threat_declaration(entry, env, defaults)})
