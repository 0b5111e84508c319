"""Scenario and sweep files: loading, validation and translation to numeric specs.

This package is the only place that imports pydantic and yaml.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError

from ...base.errors import FieldPath, InputError, Problem
from ...simulation.scenario import ScenarioSpec
from .overrides import Override, apply_overrides, attribute, texts
from .paths import unknown_key
from .scenario import NAME_PATTERN, OutputModel, Scenario, applicable_dump, to_spec
from .yamlio import Source, load_yaml

__all__ = ["LoadedScenario", "Override", "Scenario", "Source", "file_kind", "load_scenario",
           "load_yaml", "scenario_from_data", "schema", "validation_error"]


@dataclass(frozen=True)
class LoadedScenario:
    """A validated scenario: its numeric spec, its model (for the manifest) and origin."""

    spec: ScenarioSpec
    model: Scenario
    output: OutputModel
    source: Source
    overrides: tuple[Override, ...] = field(default=())

    def resolved(self) -> dict[str, Any]:
        """The scenario with every default filled in (JSON-ready), keeping only the
        fields that apply to each entry's type (a sine disturbance has no ``value``)."""
        data = applicable_dump(self.model)
        data["name"] = self.spec.name
        return data

    def override_texts(self) -> list[str]:
        """The overrides as given (``design.gamma=30``), for the manifest."""
        return texts(self.overrides)

    def identity(self) -> dict[str, Any]:
        """What identifies the experiment: the fields set to other than their defaults
        (so adding a schema field with a default changes no sweep point ID)."""
        return self.model.model_dump(mode="json", by_alias=True, exclude_defaults=True)


_TAG_KEYS = ("model", "type", "law")


@cache
def _model_names() -> frozenset[str]:
    """Class names pydantic puts into error locations for union members."""
    from . import scenario, sweep, tune

    names = set()
    for module in (scenario, sweep, tune):
        for obj in vars(module).values():
            if isinstance(obj, type) and issubclass(obj, BaseModel):
                names.add(obj.__name__)
    return frozenset(names)


def _clean_path(loc: tuple[Any, ...], data: Any) -> FieldPath:
    """Map a pydantic error location onto the document: drop union tags and
    validator names that pydantic inserts, keep keys and indices that exist."""
    out: list[str | int] = []
    cur = data
    for part in loc:
        if isinstance(cur, dict):
            if part in cur:
                out.append(part)
                cur = cur[part]
                continue
            if any(cur.get(k) == part for k in _TAG_KEYS) or not isinstance(part, str) or any(
                    c in part for c in "[](),") or part in _model_names():
                continue
            if part in ("list", "dict", "str", "float", "int", "bool"):
                continue
            out.append(part)  # a missing field
            cur = None
        elif isinstance(cur, list) and isinstance(part, int) and 0 <= part < len(cur):
            out.append(part)
            cur = cur[part]
        elif isinstance(cur, list | dict):
            continue
        else:
            break
    return tuple(out)


def _unwrap(annotation: Any, data: Any) -> Any:
    """The pydantic model an annotation stands for at this point of the document."""
    origin = get_origin(annotation)
    if origin is Annotated:
        return _unwrap(get_args(annotation)[0], data)
    if origin in (Union, UnionType):
        members = [a for a in get_args(annotation) if a is not type(None)]
        models = [_unwrap(a, data) for a in members]
        models = [m for m in models if isinstance(m, type) and issubclass(m, BaseModel)]
        if isinstance(data, dict):
            for m in models:  # discriminated: the member whose tag matches
                for key in _TAG_KEYS:
                    f = m.model_fields.get(key)
                    if f is not None and data.get(key) in get_args(f.annotation):
                        return m
        return models[0] if len(models) == 1 else annotation
    return annotation


def _model_at(root: type[BaseModel], path: FieldPath, data: Any) -> type[BaseModel] | None:
    """The model class holding the mapping at ``path`` (None if not a model)."""
    cls: Any = root
    cur = data
    for part in path:
        if isinstance(cls, type) and issubclass(cls, BaseModel):
            field = cls.model_fields.get(str(part))
            if field is None:
                return None
            cur = cur.get(part) if isinstance(cur, dict) else None
            cls = _unwrap(field.annotation, cur)
        else:
            origin = get_origin(cls)
            args = get_args(cls)
            cur = (cur[part] if isinstance(cur, dict | list) and (
                (isinstance(cur, dict) and part in cur) or (isinstance(cur, list)
                and isinstance(part, int) and part < len(cur))) else None)
            if origin is list and args:
                cls = _unwrap(args[0], cur)
            elif origin is dict and len(args) == 2:
                cls = _unwrap(args[1], cur)
            else:
                return None
    return cls if isinstance(cls, type) and issubclass(cls, BaseModel) else None


def _message(err: dict[str, Any], path: FieldPath, data: Any, root: type[BaseModel]) -> str:
    msg = err["msg"]
    kind = err["type"]
    if kind == "missing":
        return "required field is missing"
    if kind == "extra_forbidden":
        model = _model_at(root, path[:-1], data)
        key = str(path[-1]) if path else "?"
        if model is None:
            return f"unknown key {key!r}"
        allowed = sorted(f.alias or name for name, f in model.model_fields.items())
        return unknown_key(key, allowed)
    if kind.startswith("union_tag"):
        return msg.replace("Input tag", "value")
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal",
                "finite_number", "literal_error", "string_pattern_mismatch"):
        return f"{msg} (got {err.get('input')!r})"
    return msg


def validation_error(exc: ValidationError, source: Source,
                     root: type[BaseModel] = Scenario) -> InputError:
    """Turn a pydantic error into problems with clean field paths and lines.

    Errors of a union whose branches all failed are reported once, for the branch
    that got furthest into the value."""
    problems: list[tuple[Problem, str]] = []
    seen: set[tuple[FieldPath, str]] = set()
    for err in exc.errors(include_url=False):
        path = _clean_path(tuple(err["loc"]), source.data)
        message = _message(err, path, source.data, root)
        key = (path, message)
        if key in seen:
            continue
        seen.add(key)
        problems.append((Problem(message, path, source.line(path)), err["type"]))
    # A value that fits no branch of a union produces one error per branch. An error of
    # shape ("should be a valid list" for a flat list) is dropped when another branch
    # failed on the content of the same value (at or below it, or beside it in a list).
    content = [p.path for p, kind in problems if kind not in _SHAPE_ERRORS]

    def covered(path: FieldPath) -> bool:
        for other in content:
            if other[:len(path)] == path:
                return True
            if path and isinstance(path[-1], int) and other[:len(path) - 1] == path[:-1]:
                return True
        return False

    kept = [p for p, kind in problems if kind not in _SHAPE_ERRORS or not covered(p.path)]
    return InputError(kept, source.file)


_SHAPE_ERRORS = frozenset({"list_type", "dict_type", "model_type", "model_attributes_type",
                           "float_type", "string_type", "int_type", "union_tag_not_found"})


def scenario_from_data(source: Source, *, base_dir: Path | None = None,
                       name: str | None = None,
                       overrides: Sequence[Override] = ()) -> LoadedScenario:
    """Validate already-parsed data (a scenario file or a sweep point), after setting
    ``overrides`` in a copy of it; problems they cause are reported against them."""
    if not isinstance(source.data, dict):
        raise InputError.single("a scenario file must be a mapping of keys to values",
                                file=source.file)
    if overrides:
        data = apply_overrides(source.data, overrides, Scenario)
        name = next((str(o.value) for o in reversed(overrides) if o.path == "name"), name)
        try:
            loaded = scenario_from_data(Source(data=data, file=source.file,
                                               lines=source.lines),
                                        base_dir=base_dir, name=name)
        except InputError as exc:
            raise attribute(exc, overrides) from None
        return dataclasses.replace(loaded, overrides=tuple(overrides))
    try:
        model = Scenario.model_validate(source.data)
    except ValidationError as exc:
        raise validation_error(exc, source) from None
    stem = Path(source.file).stem
    resolved_name = name or model.name or stem
    if not re.fullmatch(NAME_PATTERN, resolved_name):
        # The name becomes a directory under --out: "." or ".." would escape it.
        raise InputError([Problem(
            f"scenario name {resolved_name[:60]!r}{'...' if len(resolved_name) > 60 else ''} "
            "(from the file name) is not usable as a results folder: at most 120 "
            f"characters (this one has {len(resolved_name)}), letters, digits, _ . - , "
            "starting with a letter or digit; set 'name:'",
            ("name",), source.line(("name",)))], source.file)
    try:
        spec = to_spec(model, name=resolved_name,
                       base_dir=base_dir if base_dir is not None else Path(source.file).parent)
    except InputError as exc:
        raise source.error(exc) from None
    return LoadedScenario(spec=spec, model=model, output=model.output, source=source)


def load_scenario(path: Path | str, overrides: Sequence[Override] = ()) -> LoadedScenario:
    """Read, validate and resolve a scenario file (with ``overrides`` set);
    :class:`InputError` if it is bad."""
    return scenario_from_data(load_yaml(path), overrides=overrides)


def file_kind(data: Any) -> str:
    """``sweep`` (it has ``axes``), ``tune`` (``space`` or ``objectives``) or
    ``scenario``: what a YAML document is, for ``smcsq validate``."""
    if isinstance(data, dict):
        if "axes" in data:
            return "sweep"
        if "space" in data or "objectives" in data:
            return "tune"
    return "scenario"


# A numeric field's bounds as JSON Schema names them. Pydantic leaves them under its own
# names (ge, le, gt, lt) when the number's type carries a validator of its own (the
# check that true and false are not numbers, config.scenario.Number and Integer): the
# bounds then reach the schema as keys no JSON Schema tool knows.
_BOUND_KEYWORDS = {"ge": "minimum", "le": "maximum", "gt": "exclusiveMinimum",
                   "lt": "exclusiveMaximum"}


def _json_bounds(node: Any) -> Any:
    if isinstance(node, dict):
        out = {k: _json_bounds(v) for k, v in node.items()}
        if out.get("type") in ("integer", "number"):
            for ours, theirs in _BOUND_KEYWORDS.items():
                if ours in out and theirs not in out:
                    out[theirs] = out.pop(ours)
        return out
    if isinstance(node, list):
        return [_json_bounds(v) for v in node]
    return node


def schema(model: type[BaseModel] = Scenario) -> str:
    """JSON schema of the scenario (or sweep) format."""
    return json.dumps(_json_bounds(model.model_json_schema()), indent=2)
