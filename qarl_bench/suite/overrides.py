"""``--set KEY=VALUE``: change a suite from the command line, before it is validated.

KEY is a dotted path into the suite as the chosen profile sees it (the profile already merged in, so an
override always wins): ``seeds=3``, ``budget.iterations=20``, ``evaluation.best_response.steps=1e4``.
A list entry is selected by its id in brackets, ``algorithms[qarl].params.tau=0.01``,
``environments[cartpole-swingup].robustness.pole_mass.points=5``, or by its position, ``algorithms[0]``;
a plain-string entry (``- sac``) becomes its mapping form when a key below it is set. VALUE is read as
YAML (``3``, ``3e-4``, ``true``, ``[0, 1]``, ``{iterations: 5}``); ``KEY=null`` removes the key.
Validation errors in an overridden value are located as ``--set KEY=VALUE: message``.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from typing import Any

import yaml

from qarl_bench.errors import UserError
from qarl_bench.suite.loader import MAX_DEPTH, MAX_NODES, Located, Path_, control_character
from qarl_bench.suite.schema import algorithm_id, environment_id

_TOKEN = re.compile(r"([A-Za-z_][\w-]*)|\[([^\]]+)\]|(\.)")
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")
_PLAIN_KEY = {"algorithms": "name", "environments": "preset"}


def parse(text: str) -> tuple[list[str | tuple[str]], Any]:
    """``"a.b[c]=1"`` -> (["a", "b", ("c",)], 1); a bracketed selector is a 1-tuple."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise UserError(f"--set {text}: expected KEY=VALUE, e.g. --set budget.iterations=20")
    tokens: list[str | tuple[str]] = []
    pos, key = 0, key.strip()
    expect_name = True
    while pos < len(key):
        m = _TOKEN.match(key, pos)
        if m is None or (m.group(3) and expect_name):
            raise UserError(f"--set {text}: cannot read the key at {key[pos:]!r}")
        if m.group(1):
            if not expect_name:
                raise UserError(f"--set {text}: expected '.' or '[' before {m.group(1)!r}")
            tokens.append(m.group(1))
            expect_name = False
        elif m.group(2):
            tokens.append((m.group(2).strip(),))
            expect_name = False
        else:
            expect_name = True
        pos = m.end()
    if expect_name or not isinstance(tokens[0], str):
        raise UserError(f"--set {text}: the key must start and end with a name")
    try:
        parsed = yaml.safe_load(value) if value.strip() else ""
    except yaml.YAMLError as exc:
        raise UserError(f"--set {text}: the value is not YAML ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise UserError(f"--set {text}: the value is nested more than {MAX_DEPTH} levels deep") from None
    _check_value(parsed, text)
    if isinstance(parsed, str) and _NUMBER.fullmatch(parsed.strip()):
        parsed = float(parsed)  # YAML 1.1 reads 3e-4 as text; a researcher means a number
    return tokens, parsed


def _check_value(value: Any, text: str) -> None:
    """The limits a suite file has (``qarl_bench.suite.loader``): nesting, size with aliases expanded,
    and no control character in a string."""
    count = 0

    def walk(node: Any, depth: int) -> None:
        nonlocal count
        count += 1
        if depth > MAX_DEPTH:
            raise UserError(f"--set {text}: the value is nested more than {MAX_DEPTH} levels deep")
        if count > MAX_NODES:
            raise UserError(f"--set {text}: the value has more than {MAX_NODES} entries")
        if isinstance(node, str):
            bad = control_character(node)
            if bad is not None:
                raise UserError(f"--set {text}: control character {bad!r} in a string")
        children = [*node.keys(), *node.values()] if isinstance(node, dict) else (
            node if isinstance(node, list) else [])
        for child in children:
            walk(child, depth + 1)

    walk(value, 0)


def _select(items: list, selector: str, list_key: str | None, text: str) -> int:
    if re.fullmatch(r"-?\d+", selector):
        index = int(selector)
        if not -len(items) <= index < len(items):
            raise UserError(f"--set {text}: no entry {index} in a list of {len(items)}")
        return index % len(items)
    ident = environment_id if list_key == "environments" else algorithm_id
    ids = [ident(item) for item in items]
    if selector not in ids:
        known = ", ".join(str(i) for i in ids if i is not None) or "none"
        raise UserError(f"--set {text}: no entry {selector!r} in {list_key or 'the list'}; known: {known}")
    return ids.index(selector)


def _apply_one(data: dict, tokens: list, value: Any, text: str) -> Path_:
    node: Any = data
    path: list[str | int] = []
    parent_key: str | None = None
    for i, token in enumerate(tokens):
        last = i == len(tokens) - 1
        if isinstance(token, tuple):
            if not isinstance(node, list):
                raise UserError(f"--set {text}: {'.'.join(map(str, path)) or 'the suite'} is not a list")
            index = _select(node, token[0], parent_key, text)
            path.append(index)
            if last:
                node[index] = value
                break
            if isinstance(node[index], str) and parent_key in _PLAIN_KEY:
                node[index] = {_PLAIN_KEY[parent_key]: node[index]}
            node = node[index]
            continue
        if not isinstance(node, dict):
            raise UserError(f"--set {text}: {'.'.join(map(str, path))} is not a mapping")
        path.append(token)
        if last:
            if value is None:
                node.pop(token, None)
            else:
                node[token] = value
            break
        if node.get(token) is None:
            node[token] = [] if isinstance(tokens[i + 1], tuple) else {}
        parent_key, node = token, node[token]
    return tuple(path)


def apply(doc: Located, overrides: Sequence[str]) -> Located:
    """The document with every override applied in order; their paths are located at ``--set ...``."""
    if not overrides:
        return doc
    out = Located(doc.file, copy.deepcopy(doc.data), dict(doc.positions), dict(doc.key_positions),
                  dict(getattr(doc, "origins", {})))
    if not isinstance(out.data, dict):
        return doc
    for text in overrides:
        tokens, value = parse(text)
        path = _apply_one(out.data, tokens, value, text)
        for table in (out.positions, out.key_positions, out.origins):
            for p in [p for p in table if p[: len(path)] == path]:
                del table[p]
        out.origins[path] = f"--set {text}"
    return out
