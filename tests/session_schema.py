"""Checks that a session CSV written by a test follows data_schema/trial.schema.json."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import jsonschema

from quadprobe.schemas import SCHEMA_DIR
from quadprobe.session.recording import COLUMNS, read_session


def assert_valid_session(path: Path) -> None:
    """The header is the schema's columns in order, and every typed row validates."""
    schema = json.loads((SCHEMA_DIR / "trial.schema.json").read_text())
    with path.open(newline="") as f:
        header = next(csv.reader(f))
    assert tuple(header) == tuple(schema["properties"]) == COLUMNS
    for record in read_session(path):
        jsonschema.validate(record.model_dump(mode="json"), schema)
