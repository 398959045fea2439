"""Writes `quadprobe/config/records.py` from the models: ``python -m quadprobe.config.generate``.

For every pydantic model that `ExperimentModel` reaches, a record class of the same name
(`quadprobe.config.accept.Record`) with the model's fields in order, each field's type for the
type checker, its check (type, bounds, pattern, literals, union, nested record), its default and
the model's validators, which call `quadprobe.config.rules`. The generator refuses what it cannot
mirror exactly (a constraint or a union it does not know), so that a change of the models that
the records would not follow stops here, not in a user's session.
"""

from __future__ import annotations

import functools
import inspect
import operator
import sys
import types
import typing
from pathlib import Path
from typing import Any

import annotated_types as at
from pydantic import BaseModel, Discriminator, Strict, Tag
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from quadprobe.config import models, rules

#: Where the records live in the source tree.
RECORDS = Path(__file__).with_name("records.py")

HEADER = '''"""The records of an experiment file: generated from `quadprobe.config.models` by
``python -m quadprobe.config.generate``; do not edit (`quadprobe.config.accept` says why they
exist and how they are used).
"""

from __future__ import annotations

from typing import Literal

from quadprobe.config import rules
from quadprobe.config.accept import (
    Record,
    boolean,
    chosen,
    either,
    finite,
    fixed,
    integer,
    listing,
    literal,
    mapping,
    optional,
    section,
    tagged,
    text,
)

__all__ = [{names}]
'''


class GenerateError(Exception):
    """The models hold something the records cannot mirror."""


def _unwrap(tp: Any) -> tuple[Any, list[Any]]:
    """Return a type without its Annotated layers, and their metadata (outer first)."""
    meta: list[Any] = []
    while typing.get_origin(tp) is typing.Annotated:
        args = typing.get_args(tp)
        tp, meta = args[0], [*meta, *args[1:]]
    return tp, meta


def _constraints(meta: list[Any], where: str) -> dict[str, Any]:
    """Collect bounds, lengths, pattern, discriminator and tag from metadata."""
    out: dict[str, Any] = {}
    for m in meta:
        if isinstance(m, FieldInfo):
            out.update(_constraints(list(m.metadata), where))
            if m.discriminator is not None:
                out["discriminator"] = m.discriminator
        elif isinstance(m, (at.Ge, at.Gt, at.Le, at.Lt, at.MinLen, at.MaxLen)):
            out.update(vars(m) if hasattr(m, "__dict__") else {
                k: getattr(m, k) for k in m.__dataclass_fields__})  # fmt: skip
        elif isinstance(m, Strict):
            if not m.strict:
                raise GenerateError(f"{where}: Strict(False)")
        elif isinstance(m, Discriminator):
            out["discriminator"] = m.discriminator
        elif isinstance(m, Tag):
            out["tag"] = m.tag
        elif type(m).__name__ == "AllowInfNan":
            if m.allow_inf_nan:
                raise GenerateError(f"{where}: a float that allows inf and nan")
        elif type(m).__name__ == "_PydanticGeneralMetadata":
            extra = set(vars(m)) - {"pattern", "allow_inf_nan"}
            if extra or vars(m).get("allow_inf_nan", False):
                raise GenerateError(f"{where}: metadata {vars(m)}")
            if "pattern" in vars(m):
                out["pattern"] = m.pattern
        else:
            raise GenerateError(f"{where}: unknown metadata {m!r}")
    return out


def _args(c: dict[str, Any], allowed: tuple[str, ...], where: str) -> str:
    extra = set(c) - set(allowed) - {"tag"}
    if extra:
        raise GenerateError(f"{where}: constraints {sorted(extra)} do not apply")
    return ", ".join(f"{k}={c[k]!r}" for k in allowed if k in c)


def _kinds(tp: Any) -> set[str]:
    """The kinds of raw value a check of this type can take (for unions: disjoint or refused)."""
    base, _ = _unwrap(tp)
    if base is float:
        return {"int", "float"}
    if base is int:
        return {"int"}
    if base is bool:
        return {"bool"}
    if base is str:
        return {"str"}
    if base is type(None):
        return {"none"}
    origin = typing.get_origin(base)
    if origin is typing.Literal:
        return {type(v).__name__ for v in typing.get_args(base)}
    if origin in (tuple, list):
        return {"list"}
    if origin is dict or (inspect.isclass(base) and issubclass(base, BaseModel)):
        return {"dict"}
    if origin in (typing.Union, types.UnionType):
        return set().union(*(_kinds(a) for a in typing.get_args(base)))
    raise GenerateError(f"no kinds for {tp!r}")


def _is_model(tp: Any) -> bool:
    return inspect.isclass(tp) and issubclass(tp, BaseModel)


def _check(tp: Any, meta: list[Any], where: str, reached: list[type[BaseModel]]) -> str:
    """Return the source of the check of a type with its metadata."""
    base, inner = _unwrap(tp)
    c = _constraints([*meta, *inner], where)
    origin = typing.get_origin(base)
    if base is float:
        return f"finite({_args(c, ('ge', 'gt', 'le', 'lt'), where)})"
    if base is int:
        return f"integer({_args(c, ('ge', 'gt', 'le', 'lt'), where)})"
    if base is bool:
        _args(c, (), where)
        return "boolean()"
    if base is str:
        return f"text({_args(c, ('pattern', 'min_length', 'max_length'), where)})"
    if origin is typing.Literal:
        _args(c, (), where)
        values = typing.get_args(base)
        if not all(type(v) in (str, int) for v in values):
            raise GenerateError(f"{where}: literal values {values}")
        return f"literal({', '.join(repr(v) for v in values)})"
    if origin is tuple:
        items = typing.get_args(base)
        if Ellipsis in items:
            raise GenerateError(f"{where}: a variable-length tuple")
        _args(c, (), where)
        parts = [_check(a, [], f"{where}[{i}]", reached) for i, a in enumerate(items)]
        return f"fixed({', '.join(parts)})"
    if origin is list:
        (item,) = typing.get_args(base)
        bounds = _args(c, ("min_length", "max_length"), where)
        return (
            f"listing({_check(item, [], f'{where}[]', reached)}{', ' + bounds if bounds else ''})"
        )
    if origin is dict:
        _args(c, (), where)
        key, value = typing.get_args(base)
        return (f"mapping({_check(key, [], f'{where}.key', reached)}, "
                f"{_check(value, [], f'{where}.value', reached)})")  # fmt: skip
    if _is_model(base):
        _args(c, (), where)
        _reach(base, reached)
        return f"section({base.__name__})"
    if origin in (typing.Union, types.UnionType):
        members = list(typing.get_args(base))
        disc = c.pop("discriminator", None)
        _args(c, (), where)
        if type(None) in members:
            rest = [m for m in members if m is not type(None)]
            inner_tp = rest[0] if len(rest) == 1 else functools.reduce(operator.or_, rest)
            meta_rest = [] if disc is None else [Discriminator(disc) if callable(disc) else
                                                 FieldInfo(discriminator=disc)]  # fmt: skip
            return f"optional({_check(inner_tp, meta_rest, where, reached)})"
        if isinstance(disc, str):
            entries = []
            for m in members:
                mb, _ = _unwrap(m)
                if not _is_model(mb):
                    raise GenerateError(f"{where}: a tagged union of a non-model {m!r}")
                _reach(mb, reached)
                for tag in typing.get_args(mb.model_fields[disc].annotation):
                    entries.append(f"{tag!r}: {mb.__name__}")
            return f"tagged({disc!r}, {{{', '.join(entries)}}})"
        if callable(disc):
            rule_name = getattr(disc, "__name__", "")
            if getattr(rules, rule_name, None) is not disc:
                raise GenerateError(f"{where}: the discriminator {disc!r} is not a rule")
            entries = []
            for m in members:
                mb, mm = _unwrap(m)
                tag = _constraints(mm, where).get("tag")
                if tag is None or not _is_model(mb):
                    raise GenerateError(f"{where}: member {m!r} without a tag")
                _reach(mb, reached)
                entries.append(f"{tag!r}: {mb.__name__}")
            return f"chosen(rules.{rule_name}, {{{', '.join(entries)}}})"
        if disc is not None:
            raise GenerateError(f"{where}: discriminator {disc!r}")
        kinds = [_kinds(m) for m in members]
        for i, a in enumerate(kinds):
            for b in kinds[i + 1 :]:
                if a & b:
                    raise GenerateError(f"{where}: union members overlap in {sorted(a & b)}")
        parts = [_check(m, [], where, reached) for m in members]
        return f"either({', '.join(parts)})"
    raise GenerateError(f"{where}: type {tp!r}")


def _annotation(tp: Any) -> str:
    """Return a type as the records' annotation (models by their record's name)."""
    base, _ = _unwrap(tp)
    origin = typing.get_origin(base)
    if base is type(None):
        return "None"
    if base in (float, int, bool, str):
        return str(base.__name__)
    if _is_model(base):
        return str(base.__name__)
    if origin is typing.Literal:
        return f"Literal[{', '.join(repr(v) for v in typing.get_args(base))}]"
    if origin in (tuple, list, dict):
        return f"{origin.__name__}[{', '.join(_annotation(a) for a in typing.get_args(base))}]"
    if origin in (typing.Union, types.UnionType):
        return " | ".join(_annotation(a) for a in typing.get_args(base))
    raise GenerateError(f"no annotation for {tp!r}")


def _default(field: FieldInfo, where: str) -> str:
    """Return the source of a field's default factory, or None when it is required."""
    if field.default_factory is not None:
        if field.default_factory is not list:
            raise GenerateError(f"{where}: default_factory {field.default_factory!r}")
        return "list"
    value = field.default
    if value is PydanticUndefined:
        return "None"
    if isinstance(value, BaseModel):
        given = value.model_dump(exclude_unset=True)
        return f"lambda: {type(value).__name__}.from_raw({given!r})"
    if isinstance(value, (str, int, float, bool, type(None))) or (
        isinstance(value, tuple) and all(isinstance(v, (int, float, str)) for v in value)
    ):
        return f"lambda: {value!r}"
    raise GenerateError(f"{where}: default {value!r}")


def _field_meta(field: FieldInfo) -> list[Any]:
    """A field's metadata, with its discriminator (pydantic keeps it apart)."""
    meta = list(field.metadata)
    if field.discriminator is not None:
        meta.append(Discriminator(field.discriminator) if callable(field.discriminator)
                    else FieldInfo(discriminator=field.discriminator))  # fmt: skip
    return meta


#: The models being walked (a model that contains itself is refused, not walked forever).
_OPEN: set[type[BaseModel]] = set()


def _reach(model: type[BaseModel], reached: list[type[BaseModel]]) -> None:
    """Add a model, and every model its fields name, to `reached`: dependencies first."""
    if model in reached:
        return
    if model in _OPEN:
        raise GenerateError(f"{model.__name__} contains itself: a recursive model")
    _OPEN.add(model)
    try:
        for name, field in model.model_fields.items():
            _check(field.annotation, _field_meta(field), f"{model.__name__}.{name}", reached)
    finally:
        _OPEN.discard(model)
    reached.append(model)


def _validators(model: type[BaseModel]) -> tuple[dict[str, str], list[str]]:
    """Return a model's `before` field rules (field -> rule) and `after` model rules."""
    decorators = model.__pydantic_decorators__
    before: dict[str, str] = {}
    after: list[str] = []
    for name, dec in decorators.field_validators.items():
        rule = name.removeprefix("_")
        if dec.info.mode != "before" or not hasattr(rules, rule):
            raise GenerateError(f"{model.__name__}.{name}: a field validator without its rule")
        for f in dec.info.fields:
            before[f] = f"rules.{rule}"
    for name, mdec in decorators.model_validators.items():
        rule = name.removeprefix("_")
        if mdec.info.mode != "after" or not hasattr(rules, rule):
            raise GenerateError(f"{model.__name__}.{name}: a model validator without its rule")
        after.append(f"rules.{rule}")
    others = ("validators", "root_validators", "field_serializers", "model_serializers",
              "computed_fields")  # fmt: skip
    extra = {k for k in others if getattr(decorators, k)}
    if extra:
        raise GenerateError(f"{model.__name__}: decorators {sorted(extra)}")
    if model.model_config.get("extra") != "forbid" or not model.model_config.get("frozen"):
        raise GenerateError(f"{model.__name__}: a model that is not strict and frozen")
    return before, after


def _record(model: type[BaseModel]) -> str:
    fields = model.model_fields
    lines = [f"class {model.__name__}(Record):"]
    if model.__doc__ and model.__doc__ != BaseModel.__doc__:
        doc = inspect.cleandoc(model.__doc__).replace("\n", "\n    ")
        lines.append(f'    """{doc}"""')
        lines.append("")
    slots = ", ".join(repr(n) for n in fields)
    lines.append(f"    __slots__ = ({slots},)")
    for name, field in fields.items():
        lines.append(f"    {name}: {_annotation(field.annotation)}")
    lines.append("    _fields = (")
    reached: list[type[BaseModel]] = []
    for name, field in fields.items():
        where = f"{model.__name__}.{name}"
        check = _check(field.annotation, _field_meta(field), where, reached)
        lines.append(f"        ({name!r}, {check}, {_default(field, where)}),")
    lines.append("    )")
    before, after = _validators(model)
    if before:
        inner = ", ".join(f"{k!r}: {v}" for k, v in before.items())
        lines.append(f"    _before = {{{inner}}}")
    if after:
        lines.append(f"    _after = ({', '.join(after)},)")
    return "\n".join(lines)


def records_source() -> str:
    """Return the text of records.py for the current models."""
    order: list[type[BaseModel]] = []
    _reach(models.ExperimentModel, order)  # a record names only records defined before it
    names = ", ".join(f'"{m.__name__}"' for m in sorted(order, key=lambda m: m.__name__))
    body = "\n\n\n".join(_record(m) for m in order)
    return HEADER.format(names=names) + "\n\n" + body + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write records.py (or the path given)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else RECORDS
    out.write_text(records_source(), encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
