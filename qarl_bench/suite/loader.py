"""Read a suite file safely into plain Python data, keeping the line:col of every key and value.

Safety: only a regular file is read (never a FIFO, a device or a symlink to one), at most
``MAX_BYTES`` of it; YAML's safe constructors only (no Python tags); aliases are limited so that an
"anchor bomb" cannot expand into gigabytes, nesting so that a deep document cannot exhaust the stack,
and no string may hold a control character (it would reach the terminal and the report as is).
"""

from __future__ import annotations

import os
import stat
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from qarl_bench.errors import Problem, SuiteError

MAX_BYTES = 1_000_000
MAX_ALIASES = 100
MAX_NODES = 200_000
MAX_DEPTH = 32
ALLOWED_CONTROLS = "\t\n\r"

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
            value = self.constructor.construct_object(node, deep=True)
        except yaml.constructor.ConstructorError as exc:
            raise self._error(node, f"unsupported value: {exc.problem}") from exc
        if isinstance(value, str):
            bad = control_character(value)
            if bad is not None:
                raise self._error(node, f"control character {bad!r} in a string (write it out, or drop it)")
        return value

    def _error(self, node: yaml.Node, message: str) -> SuiteError:
        m = node.start_mark
        return SuiteError([Problem(self.file, m.line + 1, m.column + 1, message)])


def control_character(text: str, allowed: str = ALLOWED_CONTROLS) -> str | None:
    """The first control character of ``text`` not in ``allowed``, or None."""
    for char in text:
        if char not in allowed and unicodedata.category(char) == "Cc":
            return char
    return None


class _CountingComposer(yaml.SafeLoader):
    """Counts alias uses and nesting while composing, so that neither anchors nor depth explode."""

    aliases = 0
    depth = 0
    file = "<string>"

    def compose_node(self, parent, index):  # noqa: D102 - PyYAML hook
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                raise self._limit(f"more than {MAX_ALIASES} aliases (anchors are limited)")
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self._limit(f"nested more than {MAX_DEPTH} levels deep")
        try:
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1

    def _limit(self, message: str) -> SuiteError:
        mark = self.peek_event().start_mark
        return SuiteError([Problem(self.file, mark.line + 1, mark.column + 1, message)])


def _position(text: str, offset: int) -> tuple[int, int]:
    """1-based (line, col) of a character offset."""
    before = text[:offset]
    return before.count("\n") + 1, offset - (before.rfind("\n") + 1) + 1


def load_text(text: str, file: str = "<string>") -> Located:
    """Parse ``text`` (one YAML document) into a Located document."""
    if len(text.encode()) > MAX_BYTES:
        raise SuiteError([Problem(file, 1, 1, f"file is larger than {MAX_BYTES} bytes")])
    loader = None
    try:
        loader = _CountingComposer(text)  # its reader checks every character at once
        loader.file = file
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        what = exc.problem or exc.context or "invalid YAML"
        raise SuiteError([Problem(file, line, col, f"invalid YAML: {what}")]) from exc
    except yaml.reader.ReaderError as exc:  # a character YAML refuses, e.g. NUL
        line, col = _position(text, exc.position)
        char = chr(exc.character) if isinstance(exc.character, int) else exc.character
        raise SuiteError([Problem(file, line, col, f"invalid YAML: character {char!r} is not "
                                                   "allowed in a suite")]) from exc
    except yaml.YAMLError as exc:
        raise SuiteError([Problem(file, 1, 1, f"invalid YAML: {exc}")]) from exc
    finally:
        if loader is not None:
            loader.dispose()
    if node is None:
        raise SuiteError([Problem(file, 1, 1, "the suite file is empty")])
    builder = _Builder(file)
    builder.doc.data = builder.build(node, ())
    if not isinstance(builder.doc.data, dict):
        raise SuiteError([Problem(file, 1, 1, "a suite must be a mapping (name:, environments:, ...)")])
    return builder.doc


def load_file(path: str | Path) -> Located:
    """Read a suite file: a regular file (symlinks followed) of at most MAX_BYTES of UTF-8."""
    name = str(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; regular files ignore it.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise SuiteError([Problem(name, 1, 1, "no such file")]) from None
    except IsADirectoryError:
        raise SuiteError([Problem(name, 1, 1, "is a directory, not a suite file")]) from None
    except OSError as exc:
        raise SuiteError([Problem(name, 1, 1, f"cannot read: {exc.strerror}")]) from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise SuiteError([Problem(name, 1, 1, "is a directory, not a suite file")])
        if not stat.S_ISREG(mode):
            raise SuiteError([Problem(name, 1, 1, "is not a regular file (a suite is a plain file)")])
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(MAX_BYTES + 1)  # never more, whatever the file claims its size is
    except OSError as exc:
        raise SuiteError([Problem(name, 1, 1, f"cannot read: {exc.strerror}")]) from None
    finally:
        os.close(fd)
    if len(data) > MAX_BYTES:
        raise SuiteError([Problem(name, 1, 1, f"file is larger than {MAX_BYTES} bytes")])
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - data.rfind(b"\n", 0, exc.start)
        raise SuiteError([Problem(name, line, col, "file is not UTF-8 text")]) from None
    return load_text(text, name)
