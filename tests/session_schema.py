"""Checks that a session CSV written by a test follows its schema in data_schema/.

A monocular session's file follows trial.schema.json, the other layouts trial-<layout>.schema.json
(stereo, motion, stereo-motion); the header says which (`quadprobe.tasks.LAYOUTS`).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import jsonschema

from quadprobe.schemas import SCHEMA_DIR, schema_file
from quadprobe.session.recording import read_on_disk
from quadprobe.session.records import MONOCULAR
from quadprobe.tasks import LAYOUTS

SCHEMA_OF = {lay.name: schema_file(lay) for lay in LAYOUTS}


def assert_valid_session(path: Path, layout: str = MONOCULAR.name) -> None:
    """The header is the schema's columns in order, and every typed row validates."""
    schema = json.loads((SCHEMA_DIR / SCHEMA_OF[layout]).read_text())
    with path.open(newline="") as f:
        header = next(csv.reader(f))
    on_disk = read_on_disk(path)
    assert on_disk.layout is not None and on_disk.layout.name == layout
    assert tuple(header) == tuple(schema["properties"]) == on_disk.layout.columns
    for _, record in on_disk.records:
        jsonschema.validate(record.model_dump(mode="json"), schema)
