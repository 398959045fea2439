"""Accepting a valid experiment without the schema library: records and their checks.

An experiment file is validated against the pydantic models of `quadprobe.config.models`, which
report every problem at once with its key path. Importing pydantic and building those models
costs more than NumPy's whole import, which every command that reads a file would pay. So a file
is first offered to the records of `quadprobe.config.records`: plain classes, generated from the
models (`python -m quadprobe.config.generate`), that check the same types, bounds, literals,
unions and rules (`quadprobe.config.rules`) on the YAML data, and take defaults from the models'.

The records never report a problem: they accept a file or give up (`RecordError`). When they
give up, the models validate the data. Either the file is wrong, and the models list its
problems, or it is right in a form the records do not take (the models' lax booleans, ``1.0``
for the literal 1, ...), and the models' values become records. The records
take a value only in the canonical form that the models take with the same result, so that
what they accept the models accept, with the same values and the same keys given
(`tests/test_records.py` compares the two on every example and on mutated files).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, TypeVar

#: A record's field check: the raw value in, the validated value out, or RecordError.
Check = Callable[[Any], Any]
R = TypeVar("R", bound="Record")


class RecordError(Exception):
    """The records do not take this value: the models decide (and say what is wrong)."""


class Record:
    """A validated, immutable section of an experiment file, with the models' interface:
    attributes, ``model_fields_set`` and ``model_dump``."""

    __slots__ = ("_given",)
    _given: frozenset[str]
    #: (name, check, default factory or None when required), in the model's field order.
    _fields: ClassVar[tuple[tuple[str, Check, Callable[[], Any] | None], ...]] = ()
    #: The model's `before` field validators: field -> rule on the raw value.
    _before: ClassVar[Mapping[str, Callable[[Any], Any]]] = {}
    #: The model's `after` validators: rules on the record.
    _after: ClassVar[tuple[Callable[[Any], None], ...]] = ()
    _names: ClassVar[frozenset[str]] = frozenset()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._names = frozenset(name for name, _, _ in cls._fields)

    def __init__(self, **data: Any) -> None:
        try:
            self._fill(data)
        except RecordError as exc:
            raise ValueError(f"{type(self).__name__}: {exc}") from None

    @classmethod
    def from_raw(cls: type[R], raw: Any) -> R:
        """Return the record of a mapping from YAML, or raise RecordError."""
        if type(raw) is not dict:
            raise RecordError(f"{cls.__name__}: a mapping, not {type(raw).__name__}")
        obj = cls.__new__(cls)
        obj._fill(raw)
        return obj

    def _fill(self, raw: dict[Any, Any]) -> None:
        for key in raw:
            if key not in self._names:
                raise RecordError(f"unknown key {key!r}")
        put = object.__setattr__
        for name, check, default in self._fields:
            if name in raw:
                value = raw[name]
                before = self._before.get(name)
                if before is not None:
                    try:
                        value = before(value)
                    except Exception as exc:
                        raise RecordError(f"{name}: {exc}") from None
                put(self, name, check(value))
            elif default is None:
                raise RecordError(f"{name} is required")
            else:
                put(self, name, default())
        put(self, "_given", frozenset(raw))
        for rule in self._after:
            try:
                rule(self)
            except Exception as exc:
                raise RecordError(str(exc)) from None

    @property
    def model_fields_set(self) -> set[str]:
        """The fields the file gave (the others hold their defaults)."""
        return set(self._given)

    def model_dump(self, mode: str = "python") -> dict[str, Any]:
        """Return the record as a dict, like the model's `model_dump` (mode "python" keeps
        tuples; "json" makes them lists)."""
        if mode not in ("python", "json"):
            raise ValueError(f"mode {mode!r}: python or json")
        out = _dump(self, mode == "json")
        assert isinstance(out, dict)
        return out

    def _values(self) -> tuple[Any, ...]:
        return tuple(getattr(self, name) for name, _, _ in self._fields)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is frozen: {name} cannot be set")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"{type(self).__name__} is frozen: {name} cannot be deleted")

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and self._values() == other._values()

    def __hash__(self) -> int:
        return hash((type(self), self._values()))

    def __repr__(self) -> str:
        inner = ", ".join(f"{name}={getattr(self, name)!r}" for name, _, _ in self._fields)
        return f"{type(self).__name__}({inner})"


def _dump(value: Any, json: bool) -> Any:
    if isinstance(value, Record):
        return {name: _dump(getattr(value, name), json) for name, _, _ in value._fields}
    if isinstance(value, tuple):
        items = [_dump(v, json) for v in value]
        return items if json else tuple(items)
    if isinstance(value, list):
        return [_dump(v, json) for v in value]
    if isinstance(value, dict):
        return {k: _dump(v, json) for k, v in value.items()}
    return value


# --- checks: each takes only the canonical form, which the models take with the same value ---


def _bounded(x: Any, ge: Any, gt: Any, le: Any, lt: Any) -> None:
    if (
        (ge is not None and not x >= ge)
        or (gt is not None and not x > gt)
        or (le is not None and not x <= le)
        or (lt is not None and not x < lt)
    ):
        raise RecordError(f"{x!r} out of bounds")


def finite(ge: float | None = None, gt: float | None = None, le: float | None = None,
           lt: float | None = None) -> Check:  # fmt: skip
    """A finite float within the bounds; an int becomes its float (never a bool)."""

    def check(v: Any) -> float:
        if type(v) is float:
            x = v
        elif type(v) is int:
            try:
                x = float(v)
            except OverflowError:
                raise RecordError(f"{v} is too large") from None
        else:
            raise RecordError(f"a number, not {type(v).__name__}")
        if not math.isfinite(x):
            raise RecordError(f"{x} is not finite")
        _bounded(x, ge, gt, le, lt)
        return x

    return check


def integer(ge: int | None = None, gt: int | None = None, le: int | None = None,
            lt: int | None = None) -> Check:  # fmt: skip
    """An int within the bounds (not a bool, not 2.0)."""

    def check(v: Any) -> int:
        if type(v) is not int:
            raise RecordError(f"an integer, not {type(v).__name__}")
        _bounded(v, ge, gt, le, lt)
        return v

    return check


def boolean() -> Check:
    """true or false (the models' lax forms, such as "yes", are theirs to take)."""

    def check(v: Any) -> bool:
        if type(v) is not bool:
            raise RecordError(f"a boolean, not {type(v).__name__}")
        return v

    return check


def text(pattern: str | None = None, min_length: int | None = None,
         max_length: int | None = None) -> Check:  # fmt: skip
    """A string; `pattern` is anchored (^...$) and must match all of it, as the models' regex
    engine matches it ($ at the very end, not before a final newline)."""
    whole = None
    if pattern is not None:
        if not (pattern.startswith("^") and pattern.endswith("$")):
            raise ValueError(f"pattern {pattern!r}: only anchored patterns (^...$)")
        whole = re.compile(pattern[1:-1])

    def check(v: Any) -> str:
        if type(v) is not str:
            raise RecordError(f"a string, not {type(v).__name__}")
        if (min_length is not None and len(v) < min_length) or (
            max_length is not None and len(v) > max_length
        ):
            raise RecordError(f"{len(v)} characters")
        if whole is not None and whole.fullmatch(v) is None:
            raise RecordError(f"{v!r} does not match {pattern}")
        return v

    return check


def literal(*values: str | int) -> Check:
    """One of the values, of its own type (True is not 1)."""

    def check(v: Any) -> str | int:
        for lit in values:
            if type(v) is type(lit) and v == lit:
                return lit
        raise RecordError(f"{v!r} is not one of {values}")

    return check


def fixed(*items: Check) -> Check:
    """A list (or tuple) of exactly these items: a tuple."""

    def check(v: Any) -> tuple[Any, ...]:
        if type(v) not in (list, tuple) or len(v) != len(items):
            raise RecordError(f"a list of {len(items)}")
        return tuple(c(x) for c, x in zip(items, v, strict=True))

    return check


def listing(item: Check, min_length: int | None = None, max_length: int | None = None) -> Check:
    """A list of items, its length within the bounds."""

    def check(v: Any) -> list[Any]:
        if type(v) is not list:
            raise RecordError(f"a list, not {type(v).__name__}")
        if (min_length is not None and len(v) < min_length) or (
            max_length is not None and len(v) > max_length
        ):
            raise RecordError(f"{len(v)} items")
        return [item(x) for x in v]

    return check


def mapping(key: Check, value: Check) -> Check:
    """A mapping of checked keys to checked values."""

    def check(v: Any) -> dict[Any, Any]:
        if type(v) is not dict:
            raise RecordError(f"a mapping, not {type(v).__name__}")
        return {key(k): value(x) for k, x in v.items()}

    return check


def optional(inner: Check) -> Check:
    """null, or the inner value."""

    def check(v: Any) -> Any:
        return None if v is None else inner(v)

    return check


def either(*options: Check) -> Check:
    """The first option that takes the value (the generator admits only options that take
    disjoint kinds of value, so at most one can)."""

    def check(v: Any) -> Any:
        for option in options:
            try:
                return option(v)
            except RecordError:
                pass
        raise RecordError(f"{v!r} fits no option")

    return check


def tagged(field: str, records: Mapping[str, type[Record]]) -> Check:
    """A mapping whose `field` names its record."""

    def check(v: Any) -> Record:
        tag = v.get(field) if type(v) is dict else None
        if type(tag) is not str or tag not in records:
            raise RecordError(f"{field} {tag!r} is not one of {sorted(records)}")
        return records[tag].from_raw(v)

    return check


def chosen(kind: Callable[[Any], str | None], records: Mapping[str, type[Record]]) -> Check:
    """A mapping whose kind (a rule's answer) names its record."""

    def check(v: Any) -> Record:
        tag = kind(v) if type(v) is dict else None
        if tag not in records:
            raise RecordError(f"kind {tag!r} is not one of {sorted(records)}")
        assert tag is not None
        return records[tag].from_raw(v)

    return check


def section(record: type[Record]) -> Check:
    """A nested record."""
    return record.from_raw
