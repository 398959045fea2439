"""Session layouts composed from column groups: every layout's header, BIDS column descriptions
and JSON Schema as they were before the groups, every example's layout, and the sidecar's
record of a session's groups.

tests/golden/layouts/ was written from the layouts as they stood before the groups (one record
class per layout): `layouts.json` holds each layout's header, its `_beh.json` column entries and
the sha256 of its schema file in data_schema/; `examples.json` the layout of every bundled
example. Nothing here regenerates them: a change to a header, a description or a schema fails
until the golden files are edited by hand, on purpose.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from quadprobe.bids import column_descriptions
from quadprobe.config import build_experiment
from quadprobe.schemas import SCHEMA_DIR, layout_schema, render, schema_file, trial_schema
from quadprobe.session.records import (
    GAUGE,
    MONOCULAR,
    ORDER,
    STAMP,
    ColumnGroup,
    Columns,
    compose,
    known_layouts,
)
from quadprobe.tasks import LAYOUTS, TASKS, task_of
from tests.cli_run import run

GOLDEN = Path(__file__).resolve().parent / "golden" / "layouts"
EXAMPLES = Path(__file__).resolve().parent.parent / "experiments"
BEFORE = json.loads((GOLDEN / "layouts.json").read_text())


#: The layouts added since the groups: the fifth task's.
ADDED = {"shape_setting"}


def test_the_layouts_are_those_before_the_groups_and_the_fifth_tasks() -> None:
    assert sorted(lay.name for lay in LAYOUTS) == sorted({*BEFORE, *ADDED})


@pytest.mark.parametrize("layout", LAYOUTS, ids=lambda lay: lay.name)
def test_a_layout_keeps_its_header_descriptions_and_schema(layout) -> None:
    text = render(trial_schema() if layout is MONOCULAR else layout_schema(layout))
    stored = (SCHEMA_DIR / schema_file(layout)).read_bytes()
    assert text.encode("utf-8") == stored  # the schema in data_schema/ is this layout's
    if layout.name in ADDED:
        return
    before = BEFORE[layout.name]
    assert layout.header.decode("ascii") == before["header"]
    assert column_descriptions(layout) == before["bids_columns"]
    assert hashlib.sha256(stored).hexdigest() == before["schema_sha256"]  # and unchanged


@pytest.mark.parametrize("layout", LAYOUTS, ids=lambda lay: lay.name)
def test_a_layout_joins_its_groups_in_the_one_order(layout) -> None:
    """Base first, the stamp last (a row cut anywhere cannot pass as complete), every group in
    `ORDER` (a task's own group at "task"), each column once."""
    names = layout.group_names
    assert names[0] == "base" and names[-1] == "stamp" and layout.columns[-1] == "timestamp_utc"
    places = [ORDER.index(n) if n in ORDER else ORDER.index("task") for n in names]
    assert places == sorted(places) and len(set(places)) == len(places)
    assert len(set(layout.columns)) == len(layout.columns)
    assert tuple(layout.record.model_fields) == layout.columns  # the record type's fields too


@pytest.mark.parametrize("example", sorted(p.name for p in EXAMPLES.glob("*.yaml")))
def test_every_example_keeps_its_layout(example: str) -> None:
    before = {**json.loads((GOLDEN / "examples.json").read_text()),
              "shape_setting.yaml": "shape_setting"}  # fmt: skip
    exp, _ = build_experiment(EXAMPLES / example, resolve=False)
    assert task_of(exp.design.task).layout(exp).name == before[example]


def test_the_sidecar_names_the_layout_and_its_groups(tmp_path: Path) -> None:
    shapes = EXAMPLES / "shapes.yaml"
    code, _, err = run("simulate", str(shapes), "--participant", "S0", "--out-dir",
                       str(tmp_path), "--no-draw")  # fmt: skip
    assert code == 0, err
    sidecar = json.loads((tmp_path / "sub-S0_ses-1_task-shapes.json").read_text())
    assert sidecar["task"] == "shape_index"
    assert sidecar["layout"] == {
        "name": "shape_index",
        "groups": ["base", "probe", "shape_index", "timing", "stamp"],
    }


def test_every_task_writes_only_its_own_layouts() -> None:
    seen = [lay for t in TASKS.values() for lay in t.layouts]
    assert len(seen) == len(set(map(id, seen))) == len(LAYOUTS)
    assert set(map(id, LAYOUTS)) <= set(map(id, known_layouts()))  # the reader knows them all


class _Toy(Columns):
    """A toy task's column."""

    toy_answer: int


def test_a_new_group_stands_at_the_task_place_and_the_stamp_stays_last() -> None:
    toy = ColumnGroup("toy", _Toy)
    layout = compose("toy-stereo", toy, stereo=True, record_name="ToyRecord", doc="A toy row.")
    assert layout.group_names == ("base", "probe", "toy", "timing", "stereo", "stamp")
    assert layout.columns.index("toy_answer") < layout.columns.index("rt_s")
    assert layout.columns[-1] == "timestamp_utc"
    again = compose("toy-stereo", toy, stereo=True, record_name="ToyRecord", doc="A toy row.")
    assert again is layout  # composing it again is the same layout
    with pytest.raises(ValueError, match="composed already"):
        compose("toy-stereo", toy, record_name="ToyRecord", doc="A toy row.")
    with pytest.raises(ValueError, match="header of another layout"):
        compose("monocular-again", GAUGE, record_name="TrialRecord", doc="again")
    with pytest.raises(ValueError, match="schema_order"):
        compose("toy-mono", toy, record_name="ToyRecord", doc="A toy row.",
                schema_order=("base", STAMP.name))  # fmt: skip
