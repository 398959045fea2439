"""The generated records take what the pydantic models take, with the same values.

A valid file is validated by `quadprobe.config.records` (no pydantic); anything the records do
not take goes to `quadprobe.config.models`. That is only right if whatever the records accept
the models accept too, with equal values and the same keys given, and if the models' values
(of a file the records did not take) become records. These tests compare the two on every
example and on seeded random mutations of them.
"""

from __future__ import annotations

import copy
import json
import math
import random
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import yaml
from pydantic import BaseModel, ValidationError

from quadprobe.config import models, records
from quadprobe.config.accept import Record, RecordError
from quadprobe.config.build import record_of
from quadprobe.config.generate import RECORDS, records_source
from quadprobe.config.identity import trial_fingerprint
from quadprobe.examples import example_files


def _given(obj: Any) -> Any:
    """The keys given at every level (records and models alike), as nested plain data."""
    if isinstance(obj, (Record, BaseModel)):
        names = [n for n, _, _ in obj._fields] if isinstance(obj, Record) else list(
            type(obj).model_fields)  # fmt: skip
        return (sorted(obj.model_fields_set), {n: _given(getattr(obj, n)) for n in names})
    if isinstance(obj, (list, tuple)):
        return [_given(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _given(v) for k, v in obj.items()}
    return None


def _same(record: Record, model: BaseModel) -> None:
    assert type(record).__name__ == type(model).__name__
    assert record.model_dump() == model.model_dump()
    assert record.model_dump(mode="json") == json.loads(model.model_dump_json())
    assert _given(record) == _given(model)


def _exact_types(a: Any, b: Any) -> None:
    """Equal dumps could hide 1 == 1.0 == True: the types must match too."""
    assert type(a) is type(b), (a, b)
    if isinstance(a, dict):
        assert list(a) == list(b)
        for k in a:
            _exact_types(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _exact_types(x, y)


def test_records_are_generated_from_the_current_models() -> None:
    assert RECORDS.read_text(encoding="utf-8") == records_source(), (
        "quadprobe/config/records.py is stale: run `python -m quadprobe.config.generate`"
    )


def _examples() -> list[tuple[str, Any]]:
    return [(p.name, yaml.safe_load(p.read_text(encoding="utf-8"))) for p in example_files()]


@pytest.mark.parametrize(("name", "data"), _examples(), ids=[n for n, _ in _examples()])
def test_every_example_is_taken_by_the_records_as_by_the_models(name: str, data: Any) -> None:
    record = records.ExperimentModel.from_raw(copy.deepcopy(data))
    model = models.ExperimentModel.model_validate(copy.deepcopy(data))
    _same(record, model)
    _exact_types(record.model_dump(), model.model_dump())
    assert record_of(model) == record
    base = Path(".")
    assert trial_fingerprint(record, base) == trial_fingerprint(model, base)


def test_a_record_is_frozen_and_compares_by_value() -> None:
    a = records.MaterialModel(albedo=0.5)
    assert a == records.MaterialModel(albedo=0.5) and a != records.MaterialModel()
    assert a.model_fields_set == {"albedo"} and records.MaterialModel().model_fields_set == set()
    with pytest.raises(AttributeError, match="frozen"):
        a.albedo = 0.2  # type: ignore[misc]
    with pytest.raises(ValueError, match="MaterialModel"):
        records.MaterialModel(albedo=2.0)
    assert hash(a) == hash(records.MaterialModel(albedo=0.5))


# --- mutations ----------------------------------------------------------------------------

#: Values a mutation puts in place of another: each type the YAML can give, the models' lax
#: forms, the bounds' neighbours, non-finite floats, a string ending in a newline (which a
#: pattern's $ must not take), and the tags of the unions.
POOL: list[Any] = [
    None, True, False, 0, 1, -1, 2, 16, 17, 64, 0.5, 1.0, -0.0, 2.0, 1e-3, 9.99e-4, 1e9, 1.1e9,
    89.999, 90.0, 180.0, 3600.0, 3600.5, 1e308, 2**63, -(2**63) - 1, 2**1100, math.inf,
    -math.inf, math.nan, "", "x", "y", "1", "yes", "on", "true", "demo\n", "a.1", "egg.0",
    "egg", "sphere", "ellipsoid", "general", "contour_match", "sRGB", "gamma", "lut", "random",
    "fixed", "frame", "trial", "random_dots", "checker", "side_by_side", "anaglyph",
    "frame_sequential", b"x", [], [1], [1, 2], [1.0, 2.0, 3.0], [0, 0, 0], ["x", 30],
    [["x", 30]], {}, {"a": 1}, {"eotf": "sRGB"}, {"u": [-1, 1]}, {"kind": "random_dots"},
    {"period_s": 1.0, "amplitude_deg": 5}, (1, 2),
]  # fmt: skip


def _paths(node: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [path]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*path, i))
    return out


def _at(node: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        node = node[p]
    return node


def _mutate(data: Any, rng: random.Random) -> Any:
    """Return a copy of the data with one (mostly) to three random changes."""
    out = copy.deepcopy(data)
    for _ in range(1 if rng.random() < 0.7 else rng.randint(2, 3)):
        paths = [p for p in _paths(out) if p]
        if not paths:
            break
        path = rng.choice(paths)
        parent, key = _at(out, path[:-1]), path[-1]
        old = parent[key]
        how = rng.random()
        if how < 0.5:
            parent[key] = copy.deepcopy(rng.choice(POOL))
        elif how < 0.65 and isinstance(parent, dict):
            del parent[key]
        elif how < 0.75 and isinstance(parent, dict):
            parent[rng.choice(["extra", "contour_match", "motion", "texture", "type", "pixel",
                               "normal", "grid", "like", "quad_buffer", "first", "seed",
                               "position_px", "slant_deg"])] = copy.deepcopy(
                rng.choice(POOL))  # fmt: skip
        elif isinstance(old, bool):  # the models' lax booleans
            parent[key] = rng.choice([int(old), str(old).lower(), "yes" if old else "no",
                                      "on" if old else "off", float(old)])  # fmt: skip
        elif isinstance(old, str) and rng.random() < 0.3:
            parent[key] = old.encode() if rng.random() < 0.5 else old + "\n"
        elif isinstance(old, int):
            parent[key] = rng.choice([float(old), old + 1, -old, old * 1000, bool(old % 2)])
        elif isinstance(old, float):
            parent[key] = rng.choice([int(old), old * 10.0, -old, old + 1e-9, math.nextafter(
                old, math.inf)])  # fmt: skip
        elif isinstance(old, list) and old:
            parent[key] = old[:-1] if rng.random() < 0.5 else [*old, copy.deepcopy(old[-1])]
        else:
            parent[key] = copy.deepcopy(rng.choice(POOL))
    return out


def _outcome(data: Any) -> str:
    """Validate one mutant both ways; return which way it went, after checking they agree."""
    try:
        record: Record | None = records.ExperimentModel.from_raw(copy.deepcopy(data))
    except RecordError:
        record = None
    try:
        model: BaseModel | None = models.ExperimentModel.model_validate(copy.deepcopy(data))
    except ValidationError:
        model = None
    if record is not None:
        assert model is not None, f"the records took what the models refuse: {data!r}"
        _same(record, model)
        _exact_types(record.model_dump(), model.model_dump())
        return "both"
    if model is not None:
        converted = record_of(model)  # the models' lax forms, made canonical
        _same(converted, model)
        return "models only"
    return "neither"


def test_records_and_models_agree_on_mutated_examples() -> None:
    """6000 seeded mutants of the examples: nothing the records take is refused by the models,
    and whatever the models take the records hold with the same values."""
    rng = random.Random(20261218)
    examples = [data for _, data in _examples()]
    seen: Counter[str] = Counter()
    for _ in range(6000):
        seen[_outcome(_mutate(rng.choice(examples), rng))] += 1
    # each way is exercised: valid mutants, lax forms only the models take, and wrong files
    assert seen["both"] > 500 and seen["models only"] > 10 and seen["neither"] > 2000, seen


@pytest.mark.parametrize(("edit", "value"), [(("schema_version",), 1.0)])
def test_the_models_lax_forms_become_records(edit: tuple[Any, ...], value: Any) -> None:
    """A form the records leave to the models (1.0 for the literal 1): the models' canonical
    value becomes a record, as the file would have given it."""
    data = yaml.safe_load((Path(__file__).parent.parent / "experiments" / "demo.yaml").read_text())
    _at(data, edit[:-1])[edit[-1]] = value
    with pytest.raises(RecordError):
        records.ExperimentModel.from_raw(copy.deepcopy(data))
    assert _outcome(data) == "models only"


@pytest.mark.parametrize(
    ("edit", "value"),
    [
        (("probes", 0, "allow_shadow"), 1),
        (("scenes", 0, "light", "cast_shadows"), "on"),
        (("probes", 0, "allow_shadow"), "true"),
    ],
)
def test_flags_are_true_or_false_in_both(edit: tuple[Any, ...], value: Any) -> None:
    """The shadow flags took 1, "on" and "true" in the models; like every flag, they are
    strict booleans in both now."""
    data = yaml.safe_load((Path(__file__).parent.parent / "experiments" / "demo.yaml").read_text())
    _at(data, edit[:-1])[edit[-1]] = value
    assert _outcome(data) == "neither"
