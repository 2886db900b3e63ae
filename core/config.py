"""One way of reading a config file: YAML (safe loader) validated by a pydantic model.

``load_model(path, Model, error)`` reads ``path``, keeps the YAML line of every key and list
item, validates the data into ``Model`` and, when anything is wrong, raises ``error`` (a
:class:`core.errors.BadInput` subclass, built with ``error.at(source, field, why, line)``)
whose one line names the file, the line and the field path::

    configs/controllers/pid.yaml:14: offboard_motors.rate.kp_yaw_1_s: Input should be greater than 0

The same words for every file (``validation_field``): ``unknown field``, ``required field
missing``, ``too few values (item 3 missing)``, or pydantic's own message.  A validator that
wants to name a field other than the one it sits on raises :class:`FieldError`.

Missing files, unreadable files and invalid YAML raise the same ``error`` type (no field).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Annotated, Any, TypeVar

from pydantic import BaseModel, Field, TypeAdapter, ValidationError

from core.errors import BadInput
from core.yamlsafe import MAX_BYTES, YamlError, parse_yaml

M = TypeVar("M")

#: numbers for config schemas: ints or floats (never a string or a bool), never inf or nan
FiniteFloat = Annotated[float, Field(allow_inf_nan=False, strict=True)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)]


class ConfigError(BadInput):
    """A config file is invalid (the generic error when a domain has none of its own)."""


class FieldError(ValueError):
    """Raised inside a pydantic validator to name a field path other than the model's own
    (``field`` is dotted, relative to the model the validator belongs to)."""

    def __init__(self, field: str, why: str) -> None:
        super().__init__(why)
        self.field = field
        self.why = why


# ---- YAML with line numbers -------------------------------------------------------------------
def compose_with_lines(text: str | bytes, source: str, error: type[BadInput] = ConfigError
                       ) -> tuple[Any, dict[tuple, int]]:
    """Parse YAML strictly (:mod:`core.yamlsafe`: no aliases, bounded depth and size, no
    duplicate keys, UTF-8, finite numbers); return ``(data, {path tuple: 1-based line})`` for
    every key and list item.  Anything refused raises ``error`` with the line of the problem."""
    try:
        return parse_yaml(text, source)
    except YamlError as exc:
        raise error.at(source, "", exc.why, exc.line) from None


# ---- pydantic errors in the project's words ---------------------------------------------------
def dotted(loc: tuple) -> str:
    """``("waypoints", 0, "speed_mps")`` -> ``waypoints[0].speed_mps``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def parse_dotted(field: str) -> tuple:
    """The inverse of :func:`dotted`."""
    loc: list = []
    for chunk in field.replace("]", "").split("."):
        name, *idx = chunk.split("[")
        if name:
            loc.append(name)
        loc.extend(int(i) for i in idx)
    return tuple(loc)


def line_of(loc: tuple, lines: Mapping[tuple, int]) -> int | None:
    """The YAML line of ``loc``, or of its nearest ancestor that has one."""
    for n in range(len(loc), -1, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def _clean_loc(loc: tuple) -> tuple:
    # pydantic inserts the type name of union members / function validators into locs
    return tuple(p for p in loc if isinstance(p, int) or not str(p).startswith(
        ("function-", "tuple[", "nullable[", "union[", "literal[", "list[", "dict[")))


def validation_field(exc: ValidationError) -> tuple[tuple, str]:
    """``(location, why)`` of a pydantic error's first entry, in the project's words (a
    :class:`FieldError` raised by a validator names its own field)."""
    err = exc.errors()[0]
    ctx_err = (err.get("ctx") or {}).get("error")
    if isinstance(ctx_err, FieldError):
        loc = tuple(_clean_loc(tuple(err["loc"]))) + parse_dotted(ctx_err.field)
        why = ctx_err.why
    else:
        loc = _clean_loc(tuple(err["loc"]))
        why = err["msg"].removeprefix("Value error, ")
        if err["type"] in ("extra_forbidden", "unexpected_keyword_argument"):
            why = "unknown field"
        elif err["type"] == "missing" and loc and isinstance(loc[-1], int):
            why = f"too few values (item {loc[-1]} missing)"
            loc = loc[:-1]
        elif err["type"] == "missing":
            why = "required field missing"
    more = len(exc.errors()) - 1
    if more:
        why += f" (and {more} more error{'s' if more > 1 else ''})"
    return loc, " ".join(why.split())


# ---- validating -------------------------------------------------------------------------------
@functools.cache
def _validator(schema: Any) -> Callable[[Any], Any]:
    if isinstance(schema, type) and issubclass(schema, BaseModel):
        return schema.model_validate
    return TypeAdapter(schema).validate_python


def validate(model: type[M], data: Any, source: str = "<dict>",
             lines: Mapping[tuple, int] | None = None,
             error: type[BadInput] = ConfigError, what: str = "config file",
             prefix: tuple = ()) -> M:
    """Validate plain data into ``model`` (a pydantic model, or a dataclass whose field types
    carry the constraints, validated through ``pydantic.TypeAdapter``); a failure raises
    ``error`` naming the field (and the line, when ``lines`` has it).  ``prefix``: where
    ``data`` sits in the file (its location, prepended to the field path; ``lines`` are
    the whole file's)."""
    lines = lines or {}
    if not isinstance(data, dict):
        where = dotted(prefix)
        raise error.at(source, where, "expected a mapping of fields" if where else
                       f"a {what} must be a YAML mapping of fields",
                       line_of(prefix, lines) if lines else None)
    try:
        return _validator(model)(data)
    except ValidationError as exc:
        loc, why = validation_field(exc)
        loc = tuple(prefix) + loc
        raise error.at(source, dotted(loc), why, line_of(loc, lines)) from None


def read_yaml(path: str | Path, error: type[BadInput] = ConfigError,
              what: str = "config file") -> tuple[Any, dict[tuple, int], str]:
    """``(data, lines, source)`` of a YAML file; ``error`` (one line) when it is missing,
    unreadable or not valid YAML.  ``source`` is the path as the messages print it."""
    p = Path(path)
    source = str(p)
    if not p.is_file():
        raise error.at(source, "", f"{what} not found")
    try:
        if p.stat().st_size > MAX_BYTES:
            raise error.at(source, "", f"{what} is larger than {MAX_BYTES} bytes")
        raw = p.read_bytes()
    except OSError as exc:
        raise error.at(source, "", f"cannot read {what}: {exc.strerror or exc}") from None
    data, lines = compose_with_lines(raw, source, error)
    return data, lines, source


def load_model(path: str | Path, model: type[M], error: type[BadInput] = ConfigError,
               what: str = "config file") -> M:
    """Read the YAML file ``path`` and validate it into ``model`` (see the module docstring)."""
    data, lines, source = read_yaml(path, error, what)
    return validate(model, data, source, lines, error, what)


__all__ = ["ConfigError", "FieldError", "FiniteFloat", "NonNegativeFloat", "PositiveFloat",
           "compose_with_lines", "dotted", "line_of", "load_model", "parse_dotted",
           "read_yaml", "validate", "validation_field"]
