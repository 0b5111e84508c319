"""YAML loading that remembers where every value came from.

``safe_load`` semantics, plus: duplicate keys are an error (PyYAML would silently keep
the last one), and a map from field paths to 1-based line numbers lets error messages
point at the offending line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ...base.errors import FieldPath, InputError, Problem
from ..readers import MAX_NUMBER_DIGITS, MAX_YAML_BYTES, read_text


@dataclass
class Source:
    """A loaded YAML document: its data, file name and line map."""

    data: Any
    file: str
    lines: dict[FieldPath, int] = field(default_factory=dict)

    def line(self, path: FieldPath) -> int | None:
        """Line of ``path``, or of its nearest ancestor present in the file."""
        path = tuple(path)
        while True:
            if path in self.lines:
                return self.lines[path]
            if not path:
                return None
            path = path[:-1]

    def error(self, exc: InputError) -> InputError:
        """``exc`` with this file and the line of each problem filled in."""
        problems = [Problem(p.message, p.path,
                            p.line if p.line is not None else self.line(p.path), p.file)
                    for p in exc.problems]
        return InputError(problems, exc.file or self.file)


def _walk(node: yaml.Node, path: FieldPath, lines: dict[FieldPath, int], file: str) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict[Any, int] = {}
        for key_node, value_node in node.value:
            key = key_node.value
            line = key_node.start_mark.line + 1
            if key in seen:
                raise InputError([Problem(
                    f"duplicate key {key!r} (first defined on line {seen[key]})",
                    (*path, key), line)], file)
            seen[key] = line
            lines[(*path, key)] = line
            _walk(value_node, (*path, key), lines, file)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[(*path, i)] = item.start_mark.line + 1
            _walk(item, (*path, i), lines, file)


# The characters YAML allows (PyYAML's reader refuses the others with a traceback of its
# own): tab, line breaks, printable ASCII, NEL, and the printable rest of Unicode.
_NOT_PRINTABLE = re.compile("[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD"
                            "\U00010000-\U0010FFFF]")
# The longest single value (a description, a name, a path): a few lines of text. Longer
# ones are copied into every manifest and report.
MAX_SCALAR_CHARS = 65_536


def _check_text(text: str, file: str) -> None:
    """Refuse a control character (NUL, BEL, ESC, DEL, ...) anywhere in the document,
    naming its line and column."""
    bad = _NOT_PRINTABLE.search(text)
    if bad is not None:
        pos = bad.start()
        line = text.count("\n", 0, pos) + 1
        column = pos - (text.rfind("\n", 0, pos) + 1) + 1
        raise InputError([Problem(
            f"column {column}: a control character (U+{ord(bad.group()):04X}) is not allowed "
            "in a YAML file (only printable text, tabs and line breaks)", (), line)], file)


class _TooLongError(yaml.YAMLError):
    """A number too long to convert (see :class:`_Loader`)."""

    def __init__(self, problem: str, mark: yaml.Mark) -> None:
        super().__init__(problem)
        self.problem, self.problem_mark = problem, mark


class _Loader(yaml.SafeLoader):
    """``safe_load``'s loader, refusing integers of more than ``MAX_NUMBER_DIGITS``
    characters before converting them (Python refuses more than 4,300 digits with an error
    of its own, and a float cannot hold such a number anyway)."""

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        if len(node.value) > MAX_NUMBER_DIGITS:
            raise _TooLongError(f"an integer of {len(node.value):,} characters is too long (at "
                                f"most {MAX_NUMBER_DIGITS})", node.start_mark)
        return super().construct_yaml_int(node)


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)


def _parse(text: str, file: str) -> tuple[Any, yaml.Node | None]:
    """The data and root node of ``text`` (``safe_load`` semantics, the limits of this
    module checked before anything is constructed)."""
    _check_text(text, file)
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is not None:
            _check_size(node, file)
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        what = problem if isinstance(exc, _TooLongError) else f"invalid YAML: {problem}"
        raise InputError([Problem(what, (), line)], file) from None
    except RecursionError:
        raise InputError.single(f"the YAML nests deeper than the parser can follow; "
                                f"scenario files nest at most {MAX_DEPTH} levels",
                                file=file) from None
    finally:
        loader.dispose()
    return data, node


def load_yaml(path: Path | str, *, text: str | None = None) -> Source:
    """Parse a YAML file (or ``text`` attributed to ``path``) into a :class:`Source`;
    the file is read through :func:`smcsq.files.readers.read_text` (a regular file of at
    most :data:`~smcsq.files.readers.MAX_YAML_BYTES`, UTF-8)."""
    file = str(path)
    if text is None:
        text = read_text(path, max_bytes=MAX_YAML_BYTES, what="file")
    data, node = _parse(text, file)
    lines: dict[FieldPath, int] = {}
    if node is not None:
        lines[()] = node.start_mark.line + 1
        _walk(node, (), lines, file)
    return Source(data=data, file=file, lines=lines)


def load_value(text: str, label: str) -> Any:
    """One YAML value given on the command line (``--set PATH=VALUE``) under the rules of
    a file; a problem is reported against ``label`` (the option as given)."""
    try:
        return _parse(text, "")[0]
    except InputError as exc:
        raise InputError([Problem(p.message, (), None, label) for p in exc.problems]) from None


# Limits on what a document may expand to: aliases let a few hundred bytes stand for
# billions of values ("billion laughs"), which validation would then walk.
MAX_VALUES = 1_000_000
MAX_DEPTH = 64


def _check_size(root: yaml.Node, file: str) -> None:
    """Reject a document that expands (through aliases) to more than ``MAX_VALUES``
    values, nests deeper than ``MAX_DEPTH`` or contains itself; linear in the number of
    distinct nodes (a shared node is counted once per use, measured once)."""
    size: dict[int, tuple[int, int]] = {}  # id -> (expanded values, depth)
    busy: set[int] = set()

    def measure(node: yaml.Node) -> tuple[int, int]:
        key = id(node)
        if key in size:
            return size[key]
        if key in busy:
            raise InputError([Problem("a YAML alias refers to a structure that contains "
                                      "it (recursive anchors are not supported)", (),
                                      node.start_mark.line + 1)], file)
        busy.add(key)
        children: list[yaml.Node] = []
        if isinstance(node, yaml.ScalarNode) and len(node.value) > MAX_SCALAR_CHARS:
            raise InputError([Problem(
                f"a value of {len(node.value):,} characters is too long (at most "
                f"{MAX_SCALAR_CHARS:,})", (), node.start_mark.line + 1)], file)
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        total, depth = 1, 0
        for child in children:
            c_total, c_depth = measure(child)
            total, depth = total + c_total, max(depth, c_depth)
            if total > MAX_VALUES:
                raise InputError([Problem(
                    f"the document expands to more than {MAX_VALUES:,} values (aliases "
                    "counted each time they are used); the limit keeps validation within "
                    "memory",
                    (), node.start_mark.line + 1)], file)
        if depth + 1 > MAX_DEPTH:
            raise InputError([Problem(f"the document nests more than {MAX_DEPTH} levels deep",
                                      (), node.start_mark.line + 1)], file)
        busy.discard(key)
        size[key] = (total, depth + 1)
        return size[key]

    measure(root)
