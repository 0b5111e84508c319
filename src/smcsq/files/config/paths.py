"""Dotted field paths (``design.gamma``, ``controllers.0.reaching.eta``): the one path
setter of the code base (sweep axes, ``--set`` overrides, tune spaces), a check of a
path against the schema, and "did you mean" suggestions for unknown keys.
"""

from __future__ import annotations

import re
from difflib import get_close_matches
from types import UnionType
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import BaseModel

# Keys joined by dots; a key of digits only is a list index of at most MAX_INDEX_DIGITS
# digits (a longer one is no list's, and Python refuses to convert 4,300 digits).
MAX_INDEX_DIGITS = 9
PATH_PATTERN = (r"^[A-Za-z_][A-Za-z0-9_]*(\.([0-9]{1,9}|[A-Za-z0-9_]*[A-Za-z_][A-Za-z0-9_]*))*$")

# Keys a user coming from other tools (python-control, Simulink, Hydra configs) types
# for ours; difflib does not find these (``t`` is too short, ``states`` is as close
# to ``state_units`` as to ``state_names``).
SUGGESTIONS = {
    "states": "state_names", "state_labels": "state_names", "inputs": "input_names",
    "input_labels": "input_names", "outputs": "C", "t": "time", "t0": "time",
    "step_time": "time", "t_end": "t_final", "tf": "t_final", "tfinal": "t_final",
    "duration": "t_final", "horizon": "t_final", "x0": "initial_state",
    "initial_conditions": "initial_state", "omega": "frequency", "freq": "frequency",
    "w": "frequency", "amp": "amplitude", "controller": "controllers", "law": "controllers",
    "laws": "controllers", "reference": "references", "refs": "references",
    "disturbance": "disturbances", "actuator": "actuators", "sensor": "sensors",
    "q": "Q", "r": "R", "g": "gamma", "kind": "type", "limit": "limits",
    "saturation": "limits", "rate": "rate_limit", "tau": "time_constant", "lag": "time_constant",
    "steps": "dt", "step": "dt", "boundary": "boundary_layer", "width": "boundary_layer",
    "phi": "boundary_layer", "gain": "eta", "k": "eta", "file": "path", "seeds": "seed",
}


def suggest(key: str, allowed: list[str]) -> str | None:
    """The valid key a user most likely meant by ``key`` (``None`` if nothing is close)."""
    target = SUGGESTIONS.get(key, SUGGESTIONS.get(key.lower()))
    if target in allowed:
        return target
    close = get_close_matches(key, allowed, n=1)
    if close:
        return close[0]
    lowered = {a.lower(): a for a in allowed}
    return lowered.get(key.lower())


def unknown_key(key: str, allowed: list[str]) -> str:
    """``unknown key 'x' (did you mean 'y'?); valid keys: ...``"""
    hint = suggest(key, allowed)
    did = f" (did you mean {hint!r}?)" if hint else ""
    return f"unknown key {key!r}{did}; valid keys: {', '.join(sorted(allowed))}"


def set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """Set ``value`` at a dotted path, creating missing mappings on the way; list
    entries are indexed by number (``controllers.1``). :class:`ValueError` (with a
    message for the user) when the path runs into a value or past a list's end."""
    keys = path.split(".")
    cur: Any = data
    for i, key in enumerate(keys):
        last = i == len(keys) - 1
        where = ".".join(keys[:i]) or "<scenario>"
        if isinstance(cur, list):
            if not key.isdigit():
                raise ValueError(f"{where} is a list; index it with a number, not {key!r}")
            k = int(key)
            if k >= len(cur):
                raise ValueError(f"{where} has {len(cur)} entries; index {k} is out of range "
                                 f"(0 to {len(cur) - 1})")
            if last:
                cur[k] = value
            else:
                cur = cur[k]
        elif isinstance(cur, dict):
            if last:
                cur[key] = value
            else:
                if key not in cur or cur[key] is None:
                    cur[key] = {}
                cur = cur[key]
        else:
            raise ValueError(f"{where} is a value ({cur!r}), not a mapping or list")


def path_keys(path: str) -> tuple[str | int, ...]:
    """``"controllers.1.name"`` as a field path ``("controllers", 1, "name")``."""
    return tuple(int(k) if k.isdigit() else k for k in path.split("."))


def valid_path_syntax(path: str) -> bool:
    return re.fullmatch(PATH_PATTERN, path) is not None


# --- Checking a path against the schema -----------------------------------------------

_TAG_KEYS = ("model", "type", "law")


def members(annotation: Any) -> list[Any]:
    """The alternatives an annotation allows (``Annotated`` and ``None`` removed)."""
    origin = get_origin(annotation)
    if origin is Annotated:
        return members(get_args(annotation)[0])
    if origin in (Union, UnionType):
        out: list[Any] = []
        for a in get_args(annotation):
            if a is not type(None):
                out += members(a)
        return out
    return [annotation]


def is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def field_keys(model: type[BaseModel]) -> dict[str, Any]:
    """A model's keys as written in files (aliases) with their annotations."""
    return {f.alias or name: f.annotation for name, f in model.model_fields.items()}


def discriminated(models: list[type[BaseModel]], data: Any) -> type[BaseModel] | None:
    """The member of a tagged union that ``data`` selects (by model/type/law)."""
    if not isinstance(data, dict):
        return None
    for m in models:
        for key in _TAG_KEYS:
            f = m.model_fields.get(key)
            if f is not None and data.get(key) in get_args(f.annotation):
                return m
    return None


def _describe(annotation: Any) -> str:
    name = getattr(annotation, "__name__", None) or str(annotation)
    return {"float": "a number", "int": "an integer", "str": "a string",
            "bool": "true or false"}.get(name, "a value")


def check_path(root: type[BaseModel], path: str, data: Any) -> tuple[int, str] | None:
    """Whether ``path`` names a field of ``root`` (``data``, the document it will be set
    in, picks the member of a tagged union). ``None`` when it does, otherwise the index
    of the first bad key and a message with the valid keys and a suggestion.

    Keys of name-indexed mappings (``references.<state>``, ``actuators.<input>``) are
    not checked here: they depend on the plant, and the scenario check names them."""
    keys = path.split(".")
    cands: list[Any] = [root]
    cur = data
    for i, key in enumerate(keys):
        alts = [m for c in cands for m in members(c)]
        if any(a is Any for a in alts):
            return None
        models = [a for a in alts if is_model(a)]
        lists = [a for a in alts if get_origin(a) is list]
        dicts = [a for a in alts if get_origin(a) is dict]
        where = ".".join(keys[:i]) or "the scenario"
        nxt = (cur.get(key) if isinstance(cur, dict) else
               cur[int(key)] if isinstance(cur, list) and key.isdigit()
               and int(key) < len(cur) else None)
        if key.isdigit() and lists:
            cands = [get_args(a)[0] for a in lists]
        elif models and not key.isdigit():
            chosen = discriminated(models, cur)
            pool = [chosen] if chosen is not None else models
            having = [field_keys(m)[key] for m in pool if key in field_keys(m)]
            if not having:
                allowed = sorted({k for m in pool for k in field_keys(m)})
                return i, f"{where}: {unknown_key(key, allowed)}"
            cands = having
        elif dicts and not key.isdigit():
            cands = [get_args(a)[1] for a in dicts]
        elif key.isdigit() and (models or dicts):
            return i, f"{where} is a mapping; use a key, not the index {key}"
        elif not key.isdigit() and lists:
            return i, f"{where} is a list; index it with a number, not {key!r}"
        else:
            return i, (f"{where} is {_describe(alts[0]) if alts else 'a value'}; it has no "
                       f"field {key!r}")
        cur = nxt
    return None
