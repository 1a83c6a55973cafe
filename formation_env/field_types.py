"""Typed fields of the scenario's dataclasses: every value is checked against its annotation
before any range check, so a scenario file with a string, a NaN or a misplaced list fails at
load with ONE message style — the file, the field's path, the value and what is expected —
instead of an ``AttributeError`` or ``TypeError`` from deep inside (docs/scenarios.md).

Accepted: a real number (Python or NumPy int/float, never ``bool`` or a string) for ``float``,
always finite; an integer (or an integral float) for ``int``; a
``str`` for ``str``; a list, tuple or 1-d NumPy array for ``tuple[...]`` (fixed or variable
length, converted to a tuple; a 0-d array counts as its number); a mapping of the
dataclass's fields (or an instance) for a nested dataclass; ``None`` where the annotation
allows it; a path name or a mapping with string keys for a path spec (``dict[str, Any]``).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from functools import cache
from typing import Any

import numpy as np


class ScenarioError(ValueError, TypeError):
    """A scenario field with a wrong type or value. A ``ValueError`` (as every bad value of the
    package) and a ``TypeError`` (for the wrong-type cases). ``owner`` is the object the field
    belongs to (``RobotParams``, ``Scenario('name')``, prefixed with the file when loaded from
    one), ``field`` its dotted path (``follower_start[1].x``)."""

    def __init__(self, owner: str, field: str, value: Any, expected: str, *, range_: bool = False):
        self.owner, self.field, self.value, self.expected = owner, field, value, expected
        self.range = range_
        verb = "is outside the allowed range" if range_ else "is not"
        where = f"{owner}.{field}" if field else owner
        super().__init__(f"{where} = {value!r} {verb} {expected}")

    def inside(self, owner: str, prefix: str) -> ScenarioError:
        """The same error as seen from ``owner``'s field ``prefix`` (a nested dataclass)."""
        field = f"{prefix}.{self.field}" if self.field else prefix
        return ScenarioError(owner, field, self.value, self.expected, range_=self.range)

    def in_file(self, filename: str) -> ScenarioError:
        """The same error, its owner prefixed by the file it was loaded from."""
        return ScenarioError(
            f"{filename}: {self.owner}", self.field, self.value, self.expected, range_=self.range
        )


def is_real(value: Any) -> bool:
    """A Python or NumPy int or float (not a bool, not a string, not complex)."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def coerce_fields(obj: Any, owner: str) -> None:
    """Check every field of the frozen dataclass ``obj`` against its annotation and store the
    canonical value (tuples for lists, floats for ints, dataclasses for mappings); float fields
    must be finite. Raises :class:`ScenarioError`."""
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        checked = _coerce(owner, f.name, value, hints[f.name])
        if checked is not value:
            object.__setattr__(obj, f.name, checked)


def _union_arms(hint: Any) -> tuple[Any, ...] | None:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return typing.get_args(hint)
    return None


def _describe(hint: Any) -> str:
    arms = _union_arms(hint)
    if arms is not None:
        return " or ".join(_describe(a) for a in arms)
    if hint is type(None):
        return "None"
    if hint is float:
        return "a finite number"
    if hint is int:
        return "an integer"
    if hint is str:
        return "a string"
    if hint is bool:
        return "true or false"
    if dataclasses.is_dataclass(hint):
        names = ", ".join(f.name for f in dataclasses.fields(hint))
        return f"a mapping of {hint.__name__} fields ({names})"
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is dict:
        return "a path name or a mapping with a 'name' (a path spec)"
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(args[0])}"
        return f"a list of {len(args)} {_plural(args[0])}"
    return str(hint)


def _plural(hint: Any) -> str:
    text = _describe(hint)
    for article in ("a ", "an "):
        if text.startswith(article):
            text = text[len(article) :]
            break
    return {"finite number": "finite numbers", "integer": "integers", "string": "strings"}.get(
        text, f"items ({text})"
    )


def _coerce(owner: str, field: str, value: Any, hint: Any) -> Any:
    if isinstance(value, np.ndarray):  # a script's arrays: 0-d as its number, 1-d as a list
        value = value.item() if value.ndim == 0 else value.tolist() if value.ndim == 1 else value
    arms = _union_arms(hint)
    if arms is not None:
        if value is None and type(None) in arms:
            return None
        concrete = [a for a in arms if a is not type(None)]
        if len(concrete) == 1:
            try:
                return _coerce(owner, field, value, concrete[0])
            except ScenarioError as error:
                if error.field != field or error.range:  # about something inside the value
                    raise
                raise ScenarioError(owner, field, value, _describe(hint)) from None
        raise TypeError(f"field_types: unsupported annotation {hint!r} of {owner}.{field}")
    if hint is Any:
        return value
    if hint is float:
        try:
            number = float(value) if is_real(value) else math.nan
        except OverflowError:  # an integer beyond the float range
            number = math.inf
        if not is_real(value) or not math.isfinite(number):
            raise ScenarioError(owner, field, value, _describe(hint))
        return number
    if hint is int:
        integral = isinstance(value, int | np.integer) or (
            isinstance(value, float | np.floating) and math.isfinite(value) and value == int(value)
        )
        if not is_real(value) or not integral:
            raise ScenarioError(owner, field, value, _describe(hint))
        return int(value)
    if hint is bool:  # true/false only: 0, 1 or "yes" are refused
        if not isinstance(value, bool | np.bool_):
            raise ScenarioError(owner, field, value, _describe(hint))
        return bool(value)
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(owner, field, value, _describe(hint))
        return value
    if dataclasses.is_dataclass(hint):
        if isinstance(value, hint):
            return value
        if not isinstance(value, Mapping):
            raise ScenarioError(owner, field, value, _describe(hint))
        return build(hint, value, owner, field)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is dict:
        if isinstance(value, str):
            return {"name": value}
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise ScenarioError(owner, field, value, _describe(hint))
        return dict(value)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ScenarioError(owner, field, value, _describe(hint))
        variable = len(args) == 2 and args[1] is Ellipsis
        if not variable and len(value) != len(args):
            raise ScenarioError(owner, field, value, _describe(hint))
        items = args[:1] * len(value) if variable else args
        return tuple(
            _coerce(owner, f"{field}[{i}]", v, h)
            for i, (v, h) in enumerate(zip(value, items, strict=True))
        )
    raise TypeError(f"field_types: unsupported annotation {hint!r} of {owner}.{field}")


def build(cls: type, data: Mapping[str, Any] | Any, owner: str, field: str) -> Any:
    """``cls(**data)`` for a nested dataclass field, its unknown keys and errors reported from
    ``owner``'s field ``field``."""
    if not isinstance(data, Mapping) or not all(isinstance(k, str) for k in data):
        raise ScenarioError(owner, field, data, _describe(cls))
    unknown_field(cls, data, owner, field)
    try:
        return cls(**data)
    except ScenarioError as error:
        raise error.inside(owner, field) from None


def unknown_field(cls: type, data: Mapping[str, Any], owner: str, field: str) -> None:
    """Raise :class:`ScenarioError` on the first key of ``data`` that is not a field of ``cls``
    (the message lists all unknown keys and the valid ones)."""
    valid = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - valid)
    if unknown:
        first = f"{field}.{unknown[0]}" if field else unknown[0]
        raise ScenarioError(
            owner, first, data[unknown[0]], f"a field of {cls.__name__}: unknown field(s) "
            f"{unknown}; valid fields: {sorted(valid)}",
        )  # fmt: skip
