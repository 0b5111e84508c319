"""``--set PATH=VALUE`` overrides: the dotted paths of sweep axes, values parsed as
YAML (``safe_load``) and validated by the same schema as the file.

A problem an override causes is reported against the override (``--set
design.gamma=abc: field 'design.gamma': ...``), not against a line of the file it
changed.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from ...base.errors import FieldPath, InputError, Problem
from .paths import MAX_INDEX_DIGITS, check_path, path_keys, set_path, valid_path_syntax
from .yamlio import load_value


@dataclass(frozen=True)
class Override:
    """One ``PATH=VALUE`` (``text`` as the user gave it, for messages and manifests)."""

    path: str
    value: Any
    text: str
    option: str = "--set"

    @property
    def label(self) -> str:
        return f"{self.option} {self.text}"

    @property
    def keys(self) -> tuple[str | int, ...]:
        return path_keys(self.path)

    def covers(self, path: FieldPath) -> bool:
        """Whether a problem at ``path`` is this override's doing (the field it set,
        something inside it, or the mapping that holds it)."""
        keys = self.keys
        n = min(len(keys), len(path))
        return n > 0 and tuple(keys[:n]) == tuple(path[:n])


def parse_override(text: str, option: str = "--set") -> Override:
    """``"design.gamma=30"`` -> ``Override("design.gamma", 30)``; the value is YAML
    (``[squaring, lqr]``, ``{scale: 0, onset: 10}``, ``1e9``, ``null``)."""
    if "=" not in text:
        raise InputError([Problem(f"expected PATH=VALUE, e.g. --set design.gamma=30, got "
                                  f"{text!r}", (), None, option)])
    path, raw = text.split("=", 1)
    path = path.strip()
    if not valid_path_syntax(path):
        raise InputError([Problem(
            f"{path[:80]!r}{'...' if len(path) > 80 else ''} is not a field path: keys "
            "joined by dots, list entries by number of at most "
            f"{MAX_INDEX_DIGITS} digits (design.gamma, actuators.u1.effectiveness, "
            "controllers.0.name)", (), None, f"{option} {_short(text)}")])
    label = f"{option} {_short(text)}"
    try:
        value = load_value(raw, label) if raw.strip() else None
    except InputError as exc:
        message = exc.problems[0].message
        if not message.startswith("invalid YAML: "):
            raise
        raise InputError([Problem(f"the value is not valid YAML ({message[14:]}); quote "
                                  "strings that contain ': ' or start with [ or {", (), None,
                                  label)]) from None
    return Override(path, value, text, option)


def _short(text: str) -> str:
    """An override as messages show it: a long one cut (a 4,400-digit value would fill
    the terminal)."""
    return text if len(text) <= 200 else f"{text[:120]}...({len(text):,} characters)"


def parse_overrides(texts: Iterable[str] | None, name: str | None = None
                    ) -> tuple[Override, ...]:
    """Every ``--set`` (all problems together) and ``--name`` as an override of
    ``name``, applied last."""
    out: list[Override] = []
    problems: list[Problem] = []
    for text in texts or ():
        try:
            out.append(parse_override(text))
        except InputError as exc:
            problems += exc.problems
    if problems:
        raise InputError(problems)
    if name is not None:
        out.append(Override("name", name, name, "--name"))
    return tuple(out)


def as_overrides(overrides: Iterable[str | Override] | dict[str, Any] | None
                 ) -> tuple[Override, ...]:
    """Overrides given to the Python API: ``{"design.gamma": 30}``, ``["design.gamma=30"]``
    or :class:`Override` objects."""
    if overrides is None:
        return ()
    if isinstance(overrides, dict):
        out = []
        for path, value in overrides.items():
            if not valid_path_syntax(str(path)):
                raise InputError([Problem(f"{path!r} is not a field path (keys joined by "
                                          "dots, list entries by number)", (), None,
                                          "overrides")])
            out.append(Override(str(path), value, f"{path}={value!r}", "overrides"))
        return tuple(out)
    items = list(overrides)
    parsed = [o for o in items if isinstance(o, Override)]
    return tuple(parsed) + parse_overrides([o for o in items if not isinstance(o, Override)])


def apply_overrides(data: dict[str, Any], overrides: Sequence[Override],
                    root: type[BaseModel], *, reserved: dict[str, str] | None = None
                    ) -> dict[str, Any]:
    """A copy of ``data`` with every override set; :class:`InputError` naming the
    override when a path is not a field of ``root`` or cannot be set. ``reserved``
    maps paths that may not be overridden to the reason."""
    out = copy.deepcopy(data)
    problems: list[Problem] = []
    for o in overrides:
        why = (reserved or {}).get(o.path)
        if why:
            problems.append(Problem(why, (), None, o.label))
            continue
        bad = check_path(root, o.path, out)
        if bad is not None:
            problems.append(Problem(bad[1], (), None, o.label))
            continue
        try:
            set_path(out, o.path, copy.deepcopy(o.value))
        except ValueError as exc:
            problems.append(Problem(str(exc), (), None, o.label))
    if problems:
        raise InputError(problems)
    return out


def attribute(exc: InputError, overrides: Sequence[Override]) -> InputError:
    """``exc`` with each problem an override caused reported against that override
    (the last one that covers it) instead of a file line."""
    if not overrides:
        return exc
    problems = []
    for p in exc.problems:
        owner = next((o for o in reversed(overrides) if p.path and o.covers(p.path)), None)
        if owner is None:
            problems.append(p)
        else:
            problems.append(Problem(p.message, p.path, None, owner.label))
    return InputError(problems, exc.file)


def texts(overrides: Sequence[Override]) -> list[str]:
    """What the manifest records: ``["design.gamma=30", "name=copy"]``."""
    return [o.text if o.option != "--name" else f"name={o.text}" for o in overrides]
