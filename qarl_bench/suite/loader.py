"""Read a suite file safely into plain Python data, keeping the line:col of every key and value.

Safety: the file is read with YAML's safe constructors only (no Python tags), its size is capped, and
aliases are limited so that an "anchor bomb" cannot expand into gigabytes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from qarl_bench.errors import Problem, SuiteError

MAX_BYTES = 1_000_000
MAX_ALIASES = 100
MAX_NODES = 200_000

Path_ = tuple[str | int, ...]
SAFE_TAGS = {f"tag:yaml.org,2002:{t}" for t in ("str", "int", "float", "bool", "null", "seq", "map",
                                                  "merge")}


@dataclass
class Located:
    """A loaded document: the data, and positions (1-based line, col) by path.

    ``positions[path]`` is where the value at ``path`` starts; ``key_positions[path]`` is where the key
    of a mapping entry starts (the better place to point at for an unknown key).
    """

    file: str
    data: Any
    positions: dict[Path_, tuple[int, int]] = field(default_factory=dict)
    key_positions: dict[Path_, tuple[int, int]] = field(default_factory=dict)
    origins: dict[Path_, str] = field(default_factory=dict)  # values set elsewhere: "--set KEY=VALUE"

    def origin(self, path: Path_) -> str | None:
        """Where a value set outside the file came from, for it and everything below it."""
        p = tuple(path)
        while p:
            if p in self.origins:
                return self.origins[p]
            p = p[:-1]
        return None

    def locate(self, path: Path_, key: bool = False) -> tuple[int, int]:
        """The position of the longest prefix of ``path`` that is known."""
        table = self.key_positions if key else self.positions
        p = tuple(path)
        while p:
            if p in table:
                return table[p]
            if not key and p in self.key_positions:
                return self.key_positions[p]
            p = p[:-1]
        return self.positions.get((), (1, 1))

    def problem(self, path: Path_, message: str, key: bool = False) -> Problem:
        origin = self.origin(path)
        if origin is not None:
            return Problem(origin, 0, 0, message)
        line, col = self.locate(path, key)
        return Problem(self.file, line, col, message)


class _Builder:
    def __init__(self, file: str):
        self.file = file
        self.doc = Located(file, None)
        self.aliases = 0
        self.nodes = 0
        self.constructor = yaml.SafeLoader("")  # only for its scalar resolution of tagged values

    def build(self, node: yaml.Node, path: Path_) -> Any:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise SuiteError([Problem(self.file, 1, 1, f"document has more than {MAX_NODES} nodes")])
        self.doc.positions[path] = (node.start_mark.line + 1, node.start_mark.column + 1)
        if node.tag not in SAFE_TAGS:
            raise self._error(node, f"unsupported tag {node.tag.replace('tag:yaml.org,2002:', '!!')!r}"
                                    " (suites hold plain data only)")
        if isinstance(node, yaml.MappingNode):
            out: dict[Any, Any] = {}
            for key_node, value_node in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    raise self._error(key_node, "merge keys ('<<') are not supported in suites")
                key = self.build(key_node, path + ("<key>",))
                if not isinstance(key, str | int | float | bool):
                    raise self._error(key_node, "mapping keys must be plain scalars")
                key = str(key) if not isinstance(key, str) else key
                if key in out:
                    raise self._error(key_node, f"duplicate key {key!r}")
                self.doc.key_positions[path + (key,)] = (
                    key_node.start_mark.line + 1,
                    key_node.start_mark.column + 1,
                )
                out[key] = self.build(value_node, path + (key,))
            self.doc.positions.pop(path + ("<key>",), None)
            return out
        if isinstance(node, yaml.SequenceNode):
            return [self.build(item, path + (i,)) for i, item in enumerate(node.value)]
        assert isinstance(node, yaml.ScalarNode)
        try:
            return self.constructor.construct_object(node, deep=True)
        except yaml.constructor.ConstructorError as exc:
            raise self._error(node, f"unsupported value: {exc.problem}") from exc

    def _error(self, node: yaml.Node, message: str) -> SuiteError:
        m = node.start_mark
        return SuiteError([Problem(self.file, m.line + 1, m.column + 1, message)])


class _CountingComposer(yaml.SafeLoader):
    """Counts alias uses while composing, so repeated anchors cannot explode the document."""

    aliases = 0
    file = "<string>"

    def compose_node(self, parent, index):  # noqa: D102 - PyYAML hook
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                mark = self.peek_event().start_mark
                raise SuiteError([Problem(self.file, mark.line + 1, mark.column + 1,
                                          f"more than {MAX_ALIASES} aliases (anchors are limited)")])
        return super().compose_node(parent, index)


def load_text(text: str, file: str = "<string>") -> Located:
    """Parse ``text`` (one YAML document) into a Located document."""
    if len(text.encode()) > MAX_BYTES:
        raise SuiteError([Problem(file, 1, 1, f"file is larger than {MAX_BYTES} bytes")])
    loader = _CountingComposer(text)
    loader.file = file
    try:
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        what = exc.problem or exc.context or "invalid YAML"
        raise SuiteError([Problem(file, line, col, f"invalid YAML: {what}")]) from exc
    except yaml.YAMLError as exc:
        raise SuiteError([Problem(file, 1, 1, f"invalid YAML: {exc}")]) from exc
    finally:
        loader.dispose()
    if node is None:
        raise SuiteError([Problem(file, 1, 1, "the suite file is empty")])
    builder = _Builder(file)
    builder.doc.data = builder.build(node, ())
    if not isinstance(builder.doc.data, dict):
        raise SuiteError([Problem(file, 1, 1, "a suite must be a mapping (name:, environments:, ...)")])
    return builder.doc


def load_file(path: str | Path) -> Located:
    p = Path(path)
    name = str(path)
    if not p.exists():
        raise SuiteError([Problem(name, 1, 1, "no such file")])
    if p.is_dir():
        raise SuiteError([Problem(name, 1, 1, "is a directory, not a suite file")])
    if p.stat().st_size > MAX_BYTES:
        raise SuiteError([Problem(name, 1, 1, f"file is larger than {MAX_BYTES} bytes")])
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise SuiteError([Problem(name, 1, 1, "file is not UTF-8 text")]) from exc
    except OSError as exc:
        raise SuiteError([Problem(name, 1, 1, f"cannot read: {exc.strerror}")]) from exc
    return load_text(text, name)
